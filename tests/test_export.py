"""``proleg export``: the exported controller equals ``proleg.control``'s.

The C export is compiled with the system C compiler (these tests are skipped, saying why,
where there is none) and run on the pad forces of a simulated episode and of a long
synthetic one; its joint targets must equal ``proleg.control``'s within 1e-12 rad in
double and 1e-5 rad in float at every step. The MicroPython module is run under CPython
(double) against the same numbers, and the JSON export is run by an independent numpy
reading of its fields.
"""

import ast
import dataclasses
import importlib.util
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from proleg.config import load_config
from proleg.control import ControllerConfig, PolicyConfig
from proleg.export import model as export_model_module
from proleg.export.model import (
    ExportRefused,
    check_covered,
    export_model,
    reference_joint_targets,
    synthetic_pad_forces,
)
from proleg.export.targets import export_files, write_files
from proleg.formats.policy_file import PolicyFile, load_policy, save_policy
from proleg.shell.cli import main
from proleg.world.episode import EpisodeRunner, make_feedback

TRAINED_RUN = Path(__file__).parent / "data" / "run_before_task_refactor"
TRAINED = TRAINED_RUN / "policy.json"
DOUBLE_TOLERANCE_RAD = 1e-12
FLOAT_TOLERANCE_RAD = 1e-5
#: Control steps of the simulated episode: the scenario's whole episode (~3 s here).
EPISODE_STEPS = 4000
#: The scenario's full episode, for the long checks without simulation.
LONG_STEPS = 4000

GCC = shutil.which("gcc")
needs_gcc = pytest.mark.skipif(
    GCC is None, reason="no C compiler: gcc is not on PATH, so the C export cannot be checked"
)
#: As strict as a microcontroller build wants: in float, no silent promotion to double.
CFLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wconversion"]
CFLAGS += ["-Wdouble-promotion", "-Wshadow"]

DRIVER = r"""
/* Reads pad forces (float64, PROLEG_N_PADS per step) on stdin and writes the joint
 * targets (float64, PROLEG_N_JOINTS per step) on stdout: one proleg_step per step. */
#include <stdio.h>

#include "proleg_controller.h"

int main(void)
{
    proleg_state state;
    double force_n[PROLEG_N_PADS];
    proleg_init(&state);
    while (fread(force_n, sizeof(double), PROLEG_N_PADS, stdin) == PROLEG_N_PADS) {
        proleg_real pads[PROLEG_N_PADS];
        proleg_real targets[PROLEG_N_JOINTS];
        double out[PROLEG_N_JOINTS];
        for (int i = 0; i < PROLEG_N_PADS; ++i) {
            pads[i] = (proleg_real)force_n[i];
        }
        proleg_step(&state, pads, targets);
        for (int j = 0; j < PROLEG_N_JOINTS; ++j) {
            out[j] = (double)targets[j];
        }
        if (fwrite(out, sizeof(double), PROLEG_N_JOINTS, stdout) != PROLEG_N_JOINTS) {
            return 1;
        }
    }
    return 0;
}
"""


def compile_c(policy: Path, precision: str, folder: Path) -> Path:
    """The C export of ``policy`` in ``precision``, compiled with the test driver."""
    write_files(folder, export_files(policy, "c", precision, 0.05))
    (folder / "driver.c").write_text(DRIVER)
    binary = folder / "driver"
    sources = [str(folder / "proleg_controller.c"), str(folder / "driver.c")]
    done = subprocess.run(
        [GCC, *CFLAGS, *sources, "-o", str(binary), "-lm"], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    return binary


def run_c(binary: Path, force_n: np.ndarray) -> np.ndarray:
    """The joint targets of the compiled export for pad forces (steps, I), (steps, J)."""
    done = subprocess.run(
        [str(binary)],
        input=np.ascontiguousarray(force_n, dtype=np.float64).tobytes(),
        capture_output=True,
        check=True,
    )
    return np.frombuffer(done.stdout, dtype=np.float64).reshape(len(force_n), -1)


def load_module(path: Path, replace: tuple[str, str] | None = None):
    """Import the MicroPython export under CPython (its text edited by ``replace``)."""
    text = path.read_text()
    if replace is not None:
        assert replace[0] in text
        text = text.replace(*replace)
    edited = path.with_name(f"edited_{len(text)}.py")
    edited.write_text(text)
    spec = importlib.util.spec_from_file_location(f"exported_{edited.stem}", edited)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def run_micropython(module, force_n: np.ndarray) -> np.ndarray:
    controller = module.Controller()
    targets = [0.0] * module.N_JOINTS
    out = []
    for row in force_n:
        assert controller.step([float(f) for f in row], targets) is targets
        out.append(list(targets))
    return np.array(out)


def worst(got: np.ndarray, expected: np.ndarray) -> float:
    assert got.shape == expected.shape
    return float(np.max(np.abs(got - expected)))


@pytest.fixture(scope="module")
def episode():
    """Pad forces and joint targets of a simulated episode of the trained policy (climb)."""
    config = load_config()
    runner = EpisodeRunner(config, 1)
    feedback, trained_with = make_feedback(str(TRAINED), config.robot.n_joints, 1)
    controller = runner.controller(feedback, trained_with)
    recording = runner.run(controller, EPISODE_STEPS, flat_speed_m_per_s=1.0, record=True)[1]
    force_n, target_rad = recording.force_n[0], recording.target_rad[0]
    # the episode touches and loses touch: eqs. 2-3 are exercised, not only the sine
    assert 0.05 < recording.contact.mean() < 0.95 and recording.module_state.min() == 0.0
    return force_n, target_rad


@pytest.fixture(scope="module")
def variants(tmp_path_factory):
    """Policies with other inputs, a bias unit, saturating weights and another Table II."""
    folder = tmp_path_factory.mktemp("variants")
    rng = np.random.default_rng(7)
    controller = ControllerConfig(
        amplitude_deg=30.0,
        period_steps=17,
        phase_difference_deg=100.0,
        tau_steps=3.0,
        touch_threshold_n=0.3,
        filter_k=2,
    )
    paths = {"trained": TRAINED}
    for inputs, use_bias in (("contact", True), ("loss_of_touch", True), ("module_state", False)):
        weights = rng.normal(0.0, 1.5, size=(7 + use_bias, 6))
        policy = PolicyConfig(use_bias=use_bias, inputs=inputs, exploration="parameter")
        name = f"{inputs}_{'bias' if use_bias else 'nobias'}"
        paths[name] = save_policy(folder / f"{name}.json", PolicyFile(weights, policy, controller))
    return paths


# -- equality on a simulated episode -------------------------------------------------------
def test_the_reference_is_the_episode_controller(episode):
    force_n, target_rad = episode
    assert np.array_equal(reference_joint_targets(load_policy(TRAINED), force_n), target_rad)


@needs_gcc
def test_c_double_equals_control_over_a_simulated_episode(episode, tmp_path):
    force_n, target_rad = episode
    binary = compile_c(TRAINED, "double", tmp_path)
    assert worst(run_c(binary, force_n), target_rad) <= DOUBLE_TOLERANCE_RAD


@needs_gcc
def test_c_float_within_1e5_rad_over_a_simulated_episode(episode, tmp_path):
    force_n, target_rad = episode
    binary = compile_c(TRAINED, "float", tmp_path)
    error = worst(run_c(binary, force_n), target_rad)
    assert 1e-9 < error <= FLOAT_TOLERANCE_RAD  # (> 1e-9: it computes in float indeed)


def test_micropython_equals_control_over_a_simulated_episode(episode, tmp_path):
    force_n, target_rad = episode
    path = write_files(tmp_path, export_files(TRAINED, "micropython", control_step_s=0.05))[0]
    assert worst(run_micropython(load_module(path), force_n), target_rad) <= DOUBLE_TOLERANCE_RAD


def test_micropython_without_math_tanh_uses_its_own(episode, tmp_path):
    """A port built without the hyperbolic functions: the module's own tanh, same numbers."""
    force_n, target_rad = episode
    path = write_files(tmp_path, export_files(TRAINED, "micropython"))[0]
    module = load_module(path, ("_tanh = math.tanh", "_tanh = math.no_tanh_on_this_port"))
    assert module._tanh.__module__ == module.__name__
    assert worst(run_micropython(module, force_n), target_rad) <= DOUBLE_TOLERANCE_RAD


def test_the_micropython_module_imports_only_math(tmp_path):
    path = write_files(tmp_path, export_files(TRAINED, "micropython"))[0]
    tree = ast.parse(path.read_text())
    imports = [n for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom))]
    assert [alias.name for n in imports for alias in n.names] == ["math"]


# -- the whole 4000 steps, without simulation ----------------------------------------------
@pytest.mark.parametrize(
    "name", ["trained", "contact_bias", "loss_of_touch_bias", "module_state_nobias"]
)
def test_every_export_over_4000_steps_of_synthetic_forces(name, variants, tmp_path):
    policy_file = load_policy(variants[name])
    model = export_model(policy_file)
    force_n = synthetic_pad_forces(
        LONG_STEPS,
        model.n_pads,
        model.touch_threshold_n,
        model.window_steps,
        np.random.default_rng(3),
    )
    expected = reference_joint_targets(policy_file, force_n)
    module = load_module(write_files(tmp_path, export_files(variants[name], "micropython"))[0])
    assert worst(run_micropython(module, force_n), expected) <= DOUBLE_TOLERANCE_RAD
    if GCC is None:
        pytest.skip("no C compiler: gcc is not on PATH (the MicroPython module was checked)")
    double = compile_c(variants[name], "double", tmp_path / "double")
    assert worst(run_c(double, force_n), expected) <= DOUBLE_TOLERANCE_RAD
    single = compile_c(variants[name], "float", tmp_path / "float")
    # the generator's phase is reduced before the sine: unreduced, t = 4000 alone costs
    # ~1e-4 rad of float32 spacing in the sine's argument
    assert worst(run_c(single, force_n), expected) <= FLOAT_TOLERANCE_RAD


def test_synthetic_forces_exercise_the_filter():
    force_n = synthetic_pad_forces(LONG_STEPS, 7, 0.5, 20, np.random.default_rng(3))
    assert np.any(force_n == 0.5) and np.any((force_n > 0) & (force_n < 0.5))
    controller = load_policy(TRAINED)
    model = export_model(controller)
    contact = force_n > model.touch_threshold_n
    assert 0.2 < contact.mean() < 0.8
    # free spells longer than the window (S = 0) and shorter ones (S stays 1)
    free = ["".join("1" if v else "0" for v in pad) for pad in (~contact).T]
    runs = [len(spell) for pad in free for spell in pad.split("0") if spell]
    assert max(runs) > model.window_steps >= min(runs)


# -- JSON: enough for another language -----------------------------------------------------
def step_from_json(document: dict, force_n: np.ndarray) -> np.ndarray:
    """An independent implementation that reads nothing but the JSON document."""
    c = document["constants"]
    weights = np.array(document["weights"])
    since = np.zeros(document["n_pads"], dtype=np.int64)
    offset = np.zeros(document["n_joints"])
    amplitude, phase = np.array(c["amplitude_rad"]), np.array(c["joint_phase_rad"])
    out, p = [], 0
    for row in force_n:
        touching = row > c["touch_threshold_n"]
        since = np.where(touching, 0, np.minimum(since + 1, c["window_steps"] + 1))
        state = (since <= c["window_steps"]).astype(float)
        x = {"module_state": state, "contact": touching.astype(float), "loss_of_touch": 1 - state}
        x = x[document["inputs"]]
        if document["use_bias"]:
            x = np.append(x, 1.0)
        lam = np.clip(np.tanh(x @ weights), -1.0, 1.0)
        offset = offset + c["adapter_gain"] * (amplitude * lam - offset)
        out.append(amplitude * np.sin(p * c["angular_rate_rad_per_step"] + phase) + offset)
        p = (p + 1) % c["period_steps"]
    return np.array(out)


@pytest.mark.parametrize("name", ["trained", "loss_of_touch_bias"])
def test_the_json_export_holds_every_constant(name, variants):
    text = export_files(variants[name], "json", control_step_s=0.05)["proleg_controller.json"]
    document = json.loads(text)
    assert (document["format"], document["format_version"]) == ("proleg-controller", 1)
    assert document["constants"]["control_step_s"] == 0.05
    vectors = document["test_vectors"]
    force_n = np.array(vectors["pad_forces_n"])
    expected = reference_joint_targets(load_policy(variants[name]), force_n)
    assert np.array_equal(np.array(vectors["joint_targets_rad"]), expected)
    assert worst(step_from_json(document, force_n), expected) <= DOUBLE_TOLERANCE_RAD
    assert document["source"]["policy_sha256"] and document["trained_with"]["controller"]


# -- what the export covers, and refusals --------------------------------------------------
def test_an_option_added_later_is_refused_unless_at_its_default():
    later = dataclasses.make_dataclass(
        "LaterControllerConfig",
        [("future_generator", str, dataclasses.field(default="sine"))],
        bases=(ControllerConfig,),
        frozen=True,
    )
    check_covered("controller", later(), export_model_module.COVERED_CONTROLLER)
    with pytest.raises(ExportRefused) as refused:
        check_covered("controller", later(future_generator="hopf"), {})
    message = str(refused.value)
    assert message.startswith("controller.future_generator = 'hopf' is not covered")
    assert "(it covers 'sine')" in message and "\n" not in message


@pytest.mark.skipif(
    "generator" not in {f.name for f in dataclasses.fields(ControllerConfig)},
    reason="controller.generator does not exist in this tree yet",
)
def test_a_generator_other_than_the_sine_is_refused(tmp_path, capsys):
    """``controller.generator`` came after the export: only its default, "sine", is covered."""
    weights = np.zeros((7, 6))
    sine = save_policy(tmp_path / "sine.json", PolicyFile(weights, controller=ControllerConfig()))
    assert main(["export", str(sine), "--target", "c", "-o", str(tmp_path / "sine")]) == 0
    capsys.readouterr()
    kinds = importlib.import_module("proleg.control.generators").GENERATOR_NAMES
    assert len(kinds) > 1
    for kind in set(kinds) - {"sine"}:
        other = ControllerConfig(generator=kind)
        path = save_policy(tmp_path / f"{kind}.json", PolicyFile(weights, controller=other))
        assert main(["export", str(path), "--target", "json", "-o", str(tmp_path / kind)]) == 2
        err = capsys.readouterr().err
        assert err.startswith(
            f"proleg export: error: controller.generator = '{kind}' is not covered by the "
            "export (it covers 'sine')"
        )
        assert err.count("\n") == 1 and not (tmp_path / kind).exists()


def test_a_value_outside_the_covered_ones_is_refused(monkeypatch):
    monkeypatch.setitem(export_model_module.COVERED_POLICY, "inputs", ("module_state",))
    with pytest.raises(ExportRefused, match=r"^policy.inputs = 'contact' is not covered"):
        export_model(PolicyFile(np.zeros((7, 6)), PolicyConfig(inputs="contact")))
    export_model(PolicyFile(np.zeros((7, 6)), PolicyConfig()))


def test_every_option_of_today_is_listed():
    """Today's options are covered by name (a new one falls to the default-only rule)."""
    for config, covered in (
        (ControllerConfig, export_model_module.COVERED_CONTROLLER),
        (PolicyConfig, export_model_module.COVERED_POLICY),
    ):
        assert set(covered) <= {f.name for f in dataclasses.fields(config)}


def test_the_cli_refuses_an_uncovered_option_in_one_line(monkeypatch, tmp_path, capsys):
    monkeypatch.delitem(export_model_module.COVERED_CONTROLLER, "filter_k")  # learnt: k = 1
    policy = save_policy(
        tmp_path / "k2.json", PolicyFile(np.zeros((7, 6)), controller=ControllerConfig(filter_k=2))
    )
    out = tmp_path / "out"
    assert main(["export", str(policy), "--target", "c", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("proleg export: error: controller.filter_k = 2 is not covered")
    assert err.count("\n") == 1 and not out.exists()


@pytest.mark.parametrize("target", ["c", "micropython", "json"])
def test_the_cli_writes_each_target(target, tmp_path, capsys):
    out = tmp_path / "new" / "folder"
    assert main(["export", str(TRAINED_RUN), "--target", target, "-o", str(out)]) == 0
    expected = export_files(TRAINED, target, "double", 0.05)
    assert sorted(p.name for p in out.iterdir()) == sorted(expected)
    for name in expected:  # (the run folder's own control step: 0.05 s)
        assert (out / name).read_text() == expected[name]
    assert capsys.readouterr().err.count("wrote ") == len(expected)


def test_the_cli_float_header_names_the_precision_and_the_control_step(tmp_path):
    assert (
        main(["export", str(TRAINED), "--target", "c", "--precision", "float", "-o", str(tmp_path)])
        == 0
    )
    header = (tmp_path / "proleg_controller.h").read_text()
    assert "typedef float proleg_real;" in header and "#define PROLEG_CONTROL_STEP_S 0.05" in header
    assert "sinf(" in (tmp_path / "proleg_controller.c").read_text()


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["missing.json", "--target", "c"], "missing.json: no such run folder or policy file"),
        (["EMPTY", "--target", "c"], "EMPTY: not a proleg run folder (no config.toml)"),
        (["BROKEN", "--target", "json"], "not a policy file or truncated"),
        ([str(TRAINED), "--target", "cobol"], "argument --target: invalid choice: 'cobol'"),
        ([str(TRAINED)], "the following arguments are required: --target"),
        ([str(TRAINED), "--target", "c", "--precision", "half"], "invalid choice: 'half'"),
        (
            [str(TRAINED), "--target", "micropython", "--precision", "float"],
            "--precision applies to --target c only",
        ),
        ([str(TRAINED), "--target", "c", "-o", "FILE"], "a file, not a folder"),
        ([str(TRAINED), "--target", "c", "-o", "FILE/sub"], "is a file, not a folder"),
        ([str(TRAINED), "--target", "c", "-o", ""], "-o: give a folder"),
        ([str(TRAINED), "--target", "c", "-o", "a\0b"], "a NUL character"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(arguments, message, tmp_path, capsys):
    (tmp_path / "EMPTY").mkdir()
    (tmp_path / "BROKEN").write_text('{"format": "proleg-pol')
    (tmp_path / "FILE").write_text("keep me")
    placeholders = ("EMPTY", "BROKEN", "FILE", "FILE/sub")
    arguments = [str(tmp_path / a) if a in placeholders else a for a in arguments]
    if "-o" not in arguments:
        arguments += ["-o", str(tmp_path / "out")]
    assert main(["export", *arguments]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err
    assert (tmp_path / "FILE").read_text() == "keep me" and not (tmp_path / "out").exists()


def test_the_export_layer_loads_no_simulator():
    code = (
        "import sys, proleg.export.targets as t; "
        "t.export_files(sys.argv[1], 'json'); "
        "assert 'mujoco' not in sys.modules, sorted(sys.modules)"
    )
    subprocess.run([sys.executable, "-c", code, str(TRAINED)], check=True)


def _policy_with(tmp_path: Path, index: tuple[int, int], value: float) -> Path:
    weights = np.zeros((7, 6))
    weights[index] = value
    path = tmp_path / "policy.json"
    save_policy(path, PolicyFile(weights))
    return path


@pytest.mark.parametrize("value", [1e39, -3.5e38])
def test_float_export_refuses_a_weight_beyond_float_range(value, tmp_path, capsys):
    policy = _policy_with(tmp_path, (2, 3), value)
    out = tmp_path / "out"
    args = ["export", str(policy), "--target", "c", "--precision", "float", "-o", str(out)]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert f"weights[2][3] = {value:g}" in err and "3.40282e+38" in err, err
    assert not out.exists()
    assert main([*args[:-3], "double", "-o", str(out)]) == 0  # double holds it
    assert "inf" not in (out / "proleg_controller.c").read_text()


def test_float_export_keeps_the_largest_float(tmp_path):
    policy = _policy_with(tmp_path, (0, 0), float(np.finfo(np.float32).max))
    assert export_files(policy, "c", "float")  # rounds to float's max, not to infinity


@pytest.mark.parametrize("value", [float("nan"), float("inf"), -float("inf")])
def test_every_target_refuses_non_finite_weights_naming_one(value, tmp_path, capsys):
    weights = np.zeros((7, 6))
    weights[4, 1] = value
    with pytest.raises(ExportRefused, match=r"weights\[4\]\[1\] = (nan|inf|-inf)"):
        export_model(PolicyFile(weights))
    policy = _policy_with(tmp_path, (4, 1), value)  # a file: refused when it is read
    for target in ("c", "micropython", "json"):
        assert main(["export", str(policy), "--target", target, "-o", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "weights[4][1]" in err, err
