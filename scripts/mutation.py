"""Mutation testing with mutmut 3, one package at a time, each with its own test selection.

mutmut reads its configuration only from ``pyproject.toml`` (or ``setup.cfg``) in the
folder it runs in, and has no option to change the test selection from the command line.
So this script copies ``src/``, ``tests/``, ``examples/`` and ``pyproject.toml`` into a
scratch folder per package (``--work``, default ``/tmp/proleg-mutation/PACKAGE``),
rewrites the copy's ``[tool.mutmut]`` to mutate that package only with that package's
test selection (:data:`PACKAGES`), runs ``mutmut run`` there and prints one line per
module: mutants, killed, survived, no tests, timeout. The repository itself is not
touched.

A second run reuses the scratch folder's ``mutants/`` (mutmut 3 re-tests only what new or
changed tests may have changed, but reruns everything once the selection changed, and a
new test file changes it); ``--fresh`` starts over, as the timed runs of docs/testing.md
do; ``--rerun`` runs only the mutants that the last run left alive, in a fresh copy, and
keeps the others' verdicts (sound while the selection only grows: a test added cannot let
a killed mutant live). Every verdict goes to the scratch folder's ``results.txt``.

Usage::

    python scripts/mutation.py                      # every package, one after the other
    python scripts/mutation.py control learners     # some of them
    python scripts/mutation.py --fresh --max-children 2 export
    python scripts/mutation.py --rerun control      # the last run's survivors again
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import time
from collections import Counter, defaultdict
from dataclasses import dataclass, field
from pathlib import Path

from proleg.shell.interrupts import run_script

ROOT = Path(__file__).resolve().parents[1]
COPIED = ("src", "tests", "examples", "pyproject.toml")

#: The fast episode tests of tests/test_episode.py that world/task.py's selection runs
#: (all but the climb test and the subprocess test).
_EPISODE_TESTS = (
    "test_open_loop_walks_head_first_on_flat",
    "test_reward_terms_add_up_exactly",
    "test_same_seed_bit_identical_twice_and_inside_a_batch",
    "test_divergence_is_an_error_naming_warning_step_and_seed",
    "test_recording_holds_every_quantity",
    "test_a_robot_that_leaves_the_track_is_frozen_and_counted_out",
)


#: The tests of tests/test_feedback_targets.py that control/'s selection runs: those on the
#: controller alone (not the episodes, the training runs or the command line).
_TARGET_TESTS = (
    "test_a_held_amplitude_input_settles_at_a_times_one_plus_kappa",
    "test_an_amplitude_input_scales_every_generator",
    "test_phase_difference_shifts_the_sine_neighbour_lags_as_written",
    "test_phase_difference_relocks_the_chains_at_the_shifted_lags",
    "test_phase_input_scales_each_oscillators_frequency",
    "test_a_high_level_of_the_wrong_width_is_refused",
    "test_a_reference_that_drives_the_offset_needs_it_listed",
    "test_a_two_target_policy_drives_both",
)

#: The tests of tests/test_imu.py that control/'s selection runs: the filter and the
#: noise on given readings, the configuration and the network's inputs (not the world).
_IMU_TESTS = (
    "test_the_gyro_rate_is_the_nose_up_pitch_rate",
    "test_the_gate_ignores_an_accelerometer_far_from_one_g",
    "test_noise_is_deterministic_per_seed_and_has_the_configured_std",
    "test_bad_imu_values_are_refused_naming_the_key",
    "test_inputs_as_a_list_and_as_the_plain_string",
    "test_the_network_reads_s_then_the_pitch",
)


#: The tests of tests/test_population.py that learners/' selection runs: the updates and
#: states of the learners themselves (not the training runs, sweeps and commands).
_POPULATION_TESTS = (
    "test_fitness_shaping",
    "test_pgpe_step_is_the_pairs_reward_difference_along_their_perturbation",
    "test_pgpe_sigma_grows_where_wider_draws_paid",
    "test_ars_uses_the_best_directions_over_their_reward_spread",
    "test_cmaes_maximises_a_quadratic_and_leaves_numpy_global_state_alone",
    "test_a_seed_alone_equals_the_seed_in_a_batch_and_a_restored_state_goes_on_alike",
    "test_a_cmaes_checkpoint_of_the_learners_old_module_restores_and_goes_on_alike",
    "test_wrong_reward_shapes_and_order_are_refused",
    "test_bad_learner_settings_name_the_key",
    "test_population_options_are_refused_under_reinforce",
)


@dataclass(frozen=True)
class Package:
    """One mutated package: what mutmut mutates, and the tests it runs on each mutant.

    Attributes:
        mutate: ``only_mutate`` globs, relative to the repository root.
        tests: ``pytest_add_cli_args_test_selection``: test files or node ids.
        extra: further ``[tool.mutmut]`` lines (TOML), e.g. the process isolation.
    """

    mutate: tuple[str, ...]
    tests: tuple[str, ...]
    extra: tuple[str, ...] = field(default=())


#: The packages and their selections (see docs/testing.md, "Mutation testing").
PACKAGES: dict[str, Package] = {
    "control": Package(
        mutate=("src/proleg/control/*",),
        tests=(
            "tests/test_control.py",
            "tests/test_mutants.py",
            "tests/test_mutants_control.py",
            "tests/test_generators.py",
            "tests/test_generator_lags.py",
            *(f"tests/test_feedback_targets.py::{name}" for name in _TARGET_TESTS),
            *(f"tests/test_imu.py::{name}" for name in _IMU_TESTS),
        ),
    ),
    "learners": Package(
        mutate=("src/proleg/learners/*",),
        tests=(
            *(f"tests/test_population.py::{name}" for name in _POPULATION_TESTS),
            "tests/test_learner_interface.py",
            "tests/test_control.py",  # eq. 9 against the log-likelihood's gradient
            "tests/test_mutants.py",
            "tests/test_mutants_learners.py",
        ),
    ),
    "export": Package(
        mutate=("src/proleg/export/*",),
        tests=("tests/test_export.py", "tests/test_mutants_export.py"),
    ),
    "task": Package(
        mutate=("src/proleg/world/task.py",),
        tests=(
            "tests/test_mutants.py",
            "tests/test_mutants_task.py",
            *(f"tests/test_episode.py::{name}" for name in _EPISODE_TESTS),
        ),
        # the MuJoCo tests may hang in mutmut's default fork workers
        extra=('process_isolation = "forkserver"',),
    ),
}

_SECTION = re.compile(r"^\[tool\.mutmut\]\n(?:(?!\[).*\n)*", re.MULTILINE)
_RESULT = re.compile(r"^\s+(\S+)__mutmut_\d+: (.+)$")


def mutmut_section(package: Package) -> str:
    """The ``[tool.mutmut]`` table that mutates ``package`` with its own selection.

    Args:
        package: The package to mutate.

    Returns:
        The TOML text of the table, ending with a blank line.
    """

    def strings(values: tuple[str, ...] | list[str]) -> str:
        return "[" + ", ".join(f'"{v}"' for v in values) + "]"

    tests = [test for test in package.tests if (ROOT / test.split("::")[0]).is_file()]
    for test in sorted(
        {t.split("::")[0] for t in package.tests} - {t.split("::")[0] for t in tests}
    ):
        print(f"mutation.py: {test} is not there, left out", file=sys.stderr)
    lines = [
        "[tool.mutmut]",
        'source_paths = ["src"]',
        f"only_mutate = {strings(package.mutate)}",
        'also_copy = ["examples"]',
        f"pytest_add_cli_args_test_selection = {strings(tests)}",
        *package.extra,
    ]
    return "\n".join(lines) + "\n\n"


def prepare(package: Package, work: Path, fresh: bool) -> None:
    """Copy the tree into ``work`` and rewrite its ``[tool.mutmut]`` for ``package``.

    Args:
        package: The package to mutate.
        work: The scratch folder; its ``mutants/`` is kept unless ``fresh``.
        fresh: Remove ``work`` first, so that every mutant is run again.
    """
    if fresh and work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True, exist_ok=True)
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info", ".pytest_cache")
    for name in COPIED:
        source, target = ROOT / name, work / name
        if target.is_dir():
            shutil.rmtree(target)
        if source.is_dir():
            shutil.copytree(source, target, ignore=ignore)
        else:
            shutil.copy2(source, target)
    pyproject = work / "pyproject.toml"
    text = pyproject.read_text(encoding="utf-8")
    if not _SECTION.search(text):
        raise SystemExit("pyproject.toml has no [tool.mutmut] table")
    pyproject.write_text(
        _SECTION.sub(lambda _: mutmut_section(package), text, count=1), encoding="utf-8"
    )


def summary(results: str) -> dict[str, Counter[str]]:
    """Statuses per module from ``mutmut results --all true``.

    Args:
        results: The command's output: lines ``    proleg.mod.x_f__mutmut_3: killed``.

    Returns:
        For each module (``proleg.control.generators``), the count of each status.
    """
    by_module: dict[str, Counter[str]] = defaultdict(Counter)
    for line in results.splitlines():
        found = _RESULT.match(line)
        if found:
            function, status = found.groups()
            # class methods are proleg.mod.xǁClassǁmethod, functions proleg.mod.x_function
            module = re.split(r"\.x(?:ǁ|_)", function)[0]
            by_module[module][status] += 1
    return dict(by_module)


def print_summary(by_module: dict[str, Counter[str]]) -> None:
    """One line per module and a total: mutants, killed, survived, no tests, timeout, raw score.

    Args:
        by_module: The statuses per module, as :func:`summary` returns them.
    """
    columns = ("killed", "survived", "no tests", "timeout")
    print(f"{'module':<40} {'mutants':>7} " + " ".join(f"{c:>8}" for c in columns) + "   score")
    total: Counter[str] = Counter()
    for module in sorted(by_module):
        counts = by_module[module]
        total.update(counts)
        _print_row(module, counts, columns)
    _print_row("total", total, columns)


def _print_row(name: str, counts: Counter[str], columns: tuple[str, ...]) -> None:
    n = sum(counts.values())
    score = 100 * counts["killed"] / n if n else float("nan")
    others = {k: v for k, v in counts.items() if k not in columns}
    print(
        f"{name:<40} {n:>7} "
        + " ".join(f"{counts[c]:>8}" for c in columns)
        + f"  {score:5.1f} %"
        + (f"  {others}" if others else "")
    )


def main() -> None:
    """Run mutmut on each chosen package in its own scratch copy and print the scores."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "packages",
        nargs="*",
        metavar="PACKAGE",
        help=f"some of {', '.join(PACKAGES)} (default: all)",
    )
    parser.add_argument(
        "--work",
        type=Path,
        default=Path("/tmp/proleg-mutation"),
        help="scratch folder, one subfolder per package (default: %(default)s)",
    )
    parser.add_argument("--max-children", type=int, default=2, help="mutmut's workers (default: 2)")
    parser.add_argument("--fresh", action="store_true", help="start over: run every mutant again")
    parser.add_argument(
        "--rerun",
        action="store_true",
        help="in a fresh copy, run again only the mutants that the last run left alive (no "
        "test, survived, timeout, ...); the killed keep their verdict (the selection may "
        "only have grown since)",
    )
    parser.add_argument(
        "--mutmut",
        default=str(Path(sys.executable).with_name("mutmut")),
        help="the mutmut command (default: next to this Python)",
    )
    args = parser.parse_args()
    unknown = [name for name in args.packages if name not in PACKAGES]
    if unknown:
        parser.error(f"unknown package {unknown[0]!r}: choose from {', '.join(PACKAGES)}")
    for name in args.packages or list(PACKAGES):
        work = args.work / name
        earlier: dict[str, str] = {}
        if args.rerun:
            if not (work / "results.txt").is_file():
                parser.error(f"--rerun: no earlier run in {work}")
            earlier = statuses((work / "results.txt").read_text(encoding="utf-8"))
        prepare(PACKAGES[name], work, args.fresh or args.rerun)
        if args.rerun:  # kept at once: a run stopped half-way leaves them there
            (work / "results.earlier.txt").write_text(_lines(earlier), encoding="utf-8")
        again = sorted(m for m, status in earlier.items() if status != "killed")
        started = time.monotonic()
        run = subprocess.run(
            [args.mutmut, "run", "--max-children", str(args.max_children), *again], cwd=work
        )
        elapsed = time.monotonic() - started
        results = subprocess.run(
            [args.mutmut, "results", "--all", "true"],
            cwd=work,
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        if args.rerun:  # the earlier verdicts, with those of the mutants run again
            results = _lines(earlier | {m: s for m, s in statuses(results).items() if m in again})
        (work / "results.txt").write_text(results, encoding="utf-8")
        print(
            f"\n{name}: mutmut run exit {run.returncode}, {elapsed:.0f} s"
            + (f" ({len(again)} mutants run again)" if args.rerun else "")
            + f"; survivors: `mutmut results` in {work}, all verdicts in its results.txt"
        )
        print_summary(summary(results))


def statuses(results: str) -> dict[str, str]:
    """Mutant name → status, from ``mutmut results --all true`` (or ``results.txt``)."""
    found = (re.match(r"^\s+(\S+): (.+)$", line) for line in results.splitlines())
    return {m.group(1): m.group(2) for m in found if m and "__mutmut_" in m.group(1)}


def _lines(verdicts: dict[str, str]) -> str:
    return "".join(f"    {name}: {status}\n" for name, status in sorted(verdicts.items()))


if __name__ == "__main__":
    run_script(main)
