"""Issue 25: outputs written whole or not at all, and starts, stops and crashes that leave
a state the next command understands.

- a Ctrl-C while the command loads (gymnasium, numpy, MuJoCo, the commands' modules: about
  a second) prints one line and exits 130, for every subcommand, as later in the command;
- every output file goes through ``proleg.formats.atomic_write.atomic_output`` (a temporary
  name in the same folder, then one rename): an interrupted render, plot, export or study
  script leaves the file that was there untouched and no temporary behind;
- a training start stopped before its first episode leaves no folder holding only
  ``.lock`` (the same command works again), and ``--resume`` of such a folder says what
  to do;
- a resume keeps one metrics row per episode;
- run.json follows the checkpoints (a kill -9 leaves it at the newest), and the resume
  note says "logged after it" only where there is a checkpoint for "it".

The same pass's ``export --precision float`` of a weight beyond float's range is refused
in ``test_export.py`` (``test_float_export_refuses_a_weight_beyond_float_range``).
"""

import csv
import fcntl
import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from helpers import ADAPTIVE, metrics_without_wall_time
from proleg.config import load_config
from proleg.formats.atomic_write import atomic_output, temporary_name, write_text_atomically
from proleg.learning.checkpoint import list_checkpoints, load_checkpoint
from proleg.learning.run_folder import METRIC_FIELDS, RunFolderLocked, RunLock, read_metrics
from proleg.learning.trainer import Trainer
from proleg.shell import plots, video
from proleg.shell.cli import build_parser, main
from proleg.world.reward import EpisodeResult

SCRIPTS = Path(__file__).resolve().parents[1] / "scripts"
DATA_RUN = Path(__file__).parent / "data" / "run_before_task_refactor"


def _only(folder: Path, *names: str) -> None:
    """``folder`` holds exactly ``names``: no temporary file is left behind."""
    assert sorted(p.name for p in folder.iterdir()) == sorted(names)


# -- Ctrl-C while the command loads -------------------------------------------------------------
SRC = Path(__file__).resolve().parents[1] / "src"
#: A ``sitecustomize`` that raises KeyboardInterrupt where the import of one module begins
#: (``PROLEG_TEST_CTRL_C_AT``): a Ctrl-C at that moment of the start, deterministically.
CTRL_C_AT = """
import os, sys

class CtrlC:
    def find_spec(self, name, path=None, target=None):
        if name == os.environ.get("PROLEG_TEST_CTRL_C_AT"):
            sys.meta_path.remove(self)
            raise KeyboardInterrupt
        return None

sys.meta_path.insert(0, CtrlC())
"""
#: What pip writes as the ``proleg`` console script.
CONSOLE_SCRIPT = """import sys
from proleg.shell.cli import main
if __name__ == "__main__":
    sys.exit(main())
"""


def _start_stopped(tmp_path: Path, at: str, args: list[str], launcher: str = "-m"):
    """``proleg ARGS`` (``launcher``: ``python -m proleg``, the console script, or ``python``
    itself) with Ctrl-C as the import of module ``at`` begins."""
    hook = tmp_path / "hook"
    hook.mkdir(exist_ok=True)
    (hook / "sitecustomize.py").write_text(CTRL_C_AT)
    script = tmp_path / "proleg"
    script.write_text(CONSOLE_SCRIPT)
    start = {"-m": ["-m", "proleg"], "console script": [str(script)], "python": []}[launcher]
    env = {**os.environ, "PYTHONPATH": f"{hook}{os.pathsep}{SRC}", "PROLEG_TEST_CTRL_C_AT": at}
    return subprocess.run(
        [sys.executable, *start, *args], capture_output=True, text=True, env=env, cwd=tmp_path
    )


@pytest.mark.parametrize("launcher", ["-m", "console script"])
@pytest.mark.parametrize(
    ("at", "said"),
    [
        ("numpy", "proleg"),  # the shell's arguments (the package root loads nothing)
        ("mujoco", "proleg"),
        ("proleg.shell.commands", "proleg"),  # while the parser is built
        ("proleg.shell.interrupts", "proleg export-xml"),  # the command is known by then
    ],
)
def test_ctrl_c_while_the_command_loads_prints_one_line(tmp_path, launcher, at, said):
    out = tmp_path / "model.xml"
    done = _start_stopped(tmp_path, at, ["export-xml", "-o", str(out)], launcher)
    assert (done.returncode, done.stderr, done.stdout) == (130, f"{said}: interrupted\n", "")
    assert not out.exists()


def test_ctrl_c_while_any_subcommand_loads_prints_one_line(tmp_path):
    commands = build_parser()._subparsers._group_actions[0].choices
    assert len(commands) > 10
    for command in commands:  # stopped as MuJoCo loads, which every command does: ~0.1 s each
        done = _start_stopped(tmp_path, "mujoco", [command, "--help"])
        assert (done.returncode, done.stderr) == (130, "proleg: interrupted\n"), command


def test_a_library_import_stopped_by_ctrl_c_still_raises(tmp_path):
    done = _start_stopped(tmp_path, "gymnasium", ["-c", "import proleg.envs"], launcher="python")
    assert done.returncode != 0 and "KeyboardInterrupt" in done.stderr
    assert "proleg: interrupted" not in done.stderr


# -- atomic_output ------------------------------------------------------------------------------
def test_atomic_output_replaces_the_file_only_when_the_block_ends(tmp_path):
    path = tmp_path / "keep.csv"
    path.write_text("old\n")
    path.chmod(0o640)
    with atomic_output(path) as temporary:
        assert temporary.parent == tmp_path and temporary.name.startswith(".keep.csv.tmp-")
        assert temporary.suffix == ".csv"  # savefig and imageio choose the format by it
        temporary.write_text("new\n")
        assert path.read_text() == "old\n"
    assert path.read_text() == "new\n" and (path.stat().st_mode & 0o777) == 0o640
    _only(tmp_path, "keep.csv")


@pytest.mark.parametrize("stop", [KeyboardInterrupt, OSError, ValueError])
def test_atomic_output_keeps_the_old_file_on_an_error_or_interrupt(tmp_path, stop):
    path = tmp_path / "keep.mp4"
    path.write_bytes(b"the whole video")
    with pytest.raises(stop), atomic_output(path) as temporary:
        temporary.write_bytes(b"half a vid")
        raise stop()
    assert path.read_bytes() == b"the whole video"
    _only(tmp_path, "keep.mp4")


def test_atomic_output_writes_devices_directly_and_follows_links(tmp_path):
    with atomic_output(os.devnull) as temporary:
        assert temporary == Path(os.devnull)
    target = tmp_path / "target.txt"
    target.write_text("old")
    (tmp_path / "link.txt").symlink_to(target)
    write_text_atomically(tmp_path / "link.txt", "new")
    assert (tmp_path / "link.txt").is_symlink() and target.read_text() == "new"
    long = tmp_path / ("x" * 250 + ".png")
    assert len(temporary_name(long).name) <= 255 and temporary_name(long).suffix == ".png"


# -- every writer goes through it ---------------------------------------------------------------
def _fake_episode(stop_after: int | None):
    """``video._episode_frames`` without a simulation or OpenGL: blank frames, then maybe
    Ctrl-C after ``stop_after`` frames (the user stops a render midway)."""

    def episode(config, controller, steps, capture, on_frame, width, height, *rest):
        for step in range(steps + 1):
            if stop_after is not None and step == stop_after:
                raise KeyboardInterrupt
            if capture(step):
                pixels = np.full((height, width, 3), 40 * (step % 6), dtype=np.uint8)
                on_frame(video.Frame(step, 0.05 * step, 0.0, pixels))
        return EpisodeResult(0.0, 0.0, 0.0, 0.0, 0.0, False, None, 0.5)

    return episode


RENDER = ["--steps", "20", "--width", "32", "--height", "32"]


def test_an_interrupted_render_leaves_the_existing_video_untouched(tmp_path, monkeypatch, capsys):
    keep = tmp_path / "keep.mp4"
    monkeypatch.setattr(video, "_episode_frames", _fake_episode(None))
    assert main(["render", "open-loop", "-o", str(keep), *RENDER]) == 0
    whole = keep.read_bytes()
    monkeypatch.setattr(video, "_episode_frames", _fake_episode(stop_after=5))
    capsys.readouterr()
    assert main(["render", "open-loop", "-o", str(keep), *RENDER]) == 130
    assert capsys.readouterr().err.strip() == "proleg render: interrupted"
    assert keep.read_bytes() == whole
    _only(tmp_path, "keep.mp4")
    strip = tmp_path / "strip.png"  # the strip of stills too
    strip.write_bytes(b"an older strip")
    monkeypatch.setattr(video, "_episode_frames", _fake_episode(stop_after=12))
    assert main(["render", "open-loop", "--frames", "3", "-o", str(strip), *RENDER]) == 130
    assert strip.read_bytes() == b"an older strip"
    _only(tmp_path, "keep.mp4", "strip.png")


def _savefig_interrupted(monkeypatch, names: list[str]) -> None:
    """matplotlib's savefig writes part of the file, then Ctrl-C comes."""

    def savefig(self, path, **kwargs):
        names.append(Path(path).name)
        Path(path).write_bytes(b"\x89PNG half")
        raise KeyboardInterrupt

    monkeypatch.setattr("matplotlib.figure.Figure.savefig", savefig)


def test_a_figure_goes_through_a_temporary_with_its_suffix(tmp_path, monkeypatch):
    out = tmp_path / "curve.png"
    plots.plot_learning_curves([DATA_RUN], out)
    whole = out.read_bytes()
    names: list[str] = []
    _savefig_interrupted(monkeypatch, names)
    with pytest.raises(KeyboardInterrupt):
        plots.plot_learning_curves([DATA_RUN], out)
    assert names[0].startswith(".curve.png.tmp-") and names[0].endswith(".png")
    assert out.read_bytes() == whole
    _only(tmp_path, "curve.png")


def _write_text_interrupted(monkeypatch) -> None:
    real = Path.write_text

    def write_text(self, text, *args, **kwargs):
        real(self, text[: len(text) // 2], *args, **kwargs)
        raise KeyboardInterrupt

    monkeypatch.setattr(Path, "write_text", write_text)


def test_an_interrupted_export_keeps_the_old_files_and_leaves_no_temporary(tmp_path, monkeypatch):
    out = tmp_path / "out"
    assert main(["export", str(DATA_RUN), "--target", "json", "-o", str(out)]) == 0
    whole = (out / "proleg_controller.json").read_text()
    _write_text_interrupted(monkeypatch)
    assert main(["export", str(DATA_RUN), "--target", "json", "-o", str(out)]) == 130
    assert (out / "proleg_controller.json").read_text() == whole
    _only(out, "proleg_controller.json")


def test_an_interrupted_export_xml_keeps_the_old_model(tmp_path, monkeypatch):
    out = tmp_path / "model.xml"
    assert main(["export-xml", "-o", str(out)]) == 0
    whole = out.read_text()
    _write_text_interrupted(monkeypatch)
    assert main(["export-xml", "-o", str(out)]) == 130
    assert out.read_text() == whole
    _only(tmp_path, "model.xml")


def _script_module(name: str):
    sys.path.insert(0, str(SCRIPTS))
    try:
        spec = importlib.util.spec_from_file_location(name, SCRIPTS / f"{name}.py")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    finally:
        sys.path.remove(str(SCRIPTS))
    return module


def test_a_study_csv_that_fails_midway_keeps_the_old_csv(tmp_path):
    write_rows = _script_module("_csv_rows").write_rows
    path = tmp_path / "study.csv"
    write_rows(str(path), [{"a": 1, "b": 2}])
    whole = path.read_text()
    with pytest.raises(ValueError):  # the second row has a key the header lacks
        write_rows(str(path), [{"a": 3, "b": 4}, {"a": 5, "c": 6}])
    assert path.read_text() == whole
    _only(tmp_path, "study.csv")


def test_a_study_figure_goes_through_a_temporary(tmp_path, monkeypatch):
    plot_cells = _script_module("plot_perturbed_cells").plot_cells
    out = tmp_path / "cells.png"
    out.write_bytes(b"an older figure")
    names: list[str] = []
    _savefig_interrupted(monkeypatch, names)
    with pytest.raises(KeyboardInterrupt):
        plot_cells([("cell", {"seed": [(1.0, True), (0.5, False)]})], out, [], "title")
    assert names[0].startswith(".cells.png.tmp-") and names[0].endswith(".png")
    assert out.read_bytes() == b"an older figure"
    _only(tmp_path, "cells.png")


# -- resume: one metrics row per episode --------------------------------------------------------
#: 6 episodes of 40 steps, a checkpoint every 2 (one update an episode: ``--learner adaptive``)
TINY = ["--episodes", "6", "--set", "episode.steps=40", "--set", "reward.flat_steps=100"]
TINY += ["--set", "training.checkpoint_every=2"]


def _train(run: Path) -> None:
    assert main(["train", *ADAPTIVE, "--quiet", "--out", str(run), *TINY]) == 0


def _crashed(run: Path, checkpoint: int, episodes: list[int]) -> None:
    """``run`` (trained to the end) as a crash leaves it: the checkpoints up to
    ``checkpoint``, metrics.csv with the rows of ``episodes`` (a repeated episode's later
    rows marked by their wall_s: 100 + k), no policy.json, run.json "running"."""
    for path in list_checkpoints(run):
        if load_checkpoint(path).episode > checkpoint:
            path.unlink()
    rows = {int(row["episode"]): row for row in read_metrics(run / "metrics.csv")}
    seen: dict[int, int] = {}
    with open(run / "metrics.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, METRIC_FIELDS, lineterminator="\n")
        writer.writeheader()
        for episode in episodes:
            seen[episode] = seen.get(episode, 0) + 1
            again = {"wall_s": f"{100 + seen[episode]}"} if seen[episode] > 1 else {}
            writer.writerow({**rows[episode], **again})
    info = json.loads((run / "run.json").read_text())
    info.update(status="running", episodes_done=0)
    (run / "run.json").write_text(json.dumps(info))
    (run / "policy.json").unlink()


@pytest.mark.parametrize(
    "episodes",
    [
        [1, 2, 3, 4, 4, 5],  # the checkpoint's own episode twice
        [1, 2, 2, 3, 4, 5],  # an episode before it twice
        [1, 2, 3, 3, 4, 4, 4, 5, 5],
    ],
)
def test_resume_keeps_one_metrics_row_per_episode_the_last(tmp_path, capsys, episodes):
    reference, run = tmp_path / "reference", tmp_path / "run"
    _train(reference)
    _train(run)
    _crashed(run, 4, episodes)
    capsys.readouterr()
    assert main(["train", "--quiet", "--resume", str(run)]) == 0
    err = capsys.readouterr().err
    assert "resuming from the checkpoint after episode 4 of 6" in err and "skipping" not in err
    rows = read_metrics(run / "metrics.csv")
    assert [int(row["episode"]) for row in rows] == [1, 2, 3, 4, 5, 6]
    repeated = max(e for e in set(episodes) if e <= 4 and episodes.count(e) > 1)
    assert rows[repeated - 1]["wall_s"] == f"{100 + episodes.count(repeated)}"  # the last row
    assert metrics_without_wall_time(run) == metrics_without_wall_time(reference)


# -- run.json follows the checkpoints; the resume note --------------------------------------------
def test_run_json_says_the_newest_checkpoint_at_every_moment_of_a_training(tmp_path, monkeypatch):
    run = tmp_path / "run"
    seen = []
    real = Trainer._round  # a round of the trainer's loop: one episode of eq. 9's learner

    def episode(self):  # the state a kill -9 before this episode leaves
        info = json.loads((run / "run.json").read_text())
        newest = max((load_checkpoint(p).episode for p in list_checkpoints(run)), default=0)
        seen.append((info["status"], info["episodes_done"], newest))
        return real(self)

    monkeypatch.setattr(Trainer, "_round", episode)
    _train(run)
    assert seen == [("running", n, n) for n in (0, 0, 2, 2, 4, 4)]
    info = json.loads((run / "run.json").read_text())
    assert info["status"] == "finished" and info["episodes_done"] == 6


def test_a_killed_run_resumes_from_its_checkpoint_and_run_json_catches_up(tmp_path, capsys):
    run = tmp_path / "run"
    _train(run)
    _crashed(run, 4, [1, 2, 3, 4, 5])  # kill -9 after episode 5: run.json from the start
    capsys.readouterr()
    assert main(["train", "--quiet", "--resume", str(run), "--episodes", "4"]) == 0
    assert "all 4 episodes are done: nothing to train" in capsys.readouterr().err
    info = json.loads((run / "run.json").read_text())
    assert info["status"] == "finished" and info["episodes_done"] == 4


@pytest.mark.parametrize(
    ("checkpoint", "episodes", "note"),
    [
        (0, [1], "no checkpoint yet: training starts from episode 0 of 6 (the logged episode 1 "
         "runs again)"),
        (0, [1, 2, 3], "no checkpoint yet: training starts from episode 0 of 6 (the logged "
         "episodes 1-3 run again)"),
        (2, [1], "training starts over from episode 0 of 6 (the logged episode 1 runs "
         "again)"),
        (2, [1, 2, 3], "resuming from the checkpoint after episode 2 of 6 (episode 3, logged "
         "after it, runs again)"),
        (2, [1, 2, 3, 4], "resuming from the checkpoint after episode 2 of 6 (episodes 3-4, "
         "logged after it, run again)"),
    ],
)  # fmt: skip
def test_the_resume_note_says_after_it_only_after_a_checkpoint(
    tmp_path, capsys, checkpoint, episodes, note
):
    run = tmp_path / "run"
    _train(run)
    _crashed(run, checkpoint, episodes)
    capsys.readouterr()
    assert main(["train", "--quiet", "--resume", str(run)]) == 0
    assert f"proleg train: {note}\n" in capsys.readouterr().err


# -- a training start stopped before its first episode ----------------------------------------
def _interrupt_in(monkeypatch, name: str) -> None:
    """Ctrl-C inside ``proleg.learning.trainer.NAME`` (v0's measurement, run.json, ...)."""

    def stopped(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(f"proleg.learning.trainer.{name}", stopped)


@pytest.mark.parametrize("where", ["flat_speed", "versions", "MetricsLog"])
@pytest.mark.parametrize("existed", [False, True])
def test_a_start_stopped_before_its_first_episode_leaves_nothing(
    tmp_path, monkeypatch, capsys, where, existed
):
    run = tmp_path / "new" / "run"
    if existed:  # an empty folder the user made: it stays, empty
        run.mkdir(parents=True)
    command = ["train", *ADAPTIVE, "--quiet", "--out", str(run), *TINY]
    with monkeypatch.context() as patch:
        _interrupt_in(patch, where)
        assert main(command) == 130
    assert capsys.readouterr().err == "proleg train: interrupted\n"
    if existed:
        _only(run)
    else:
        _only(tmp_path)  # the folders made for the run are gone
    assert main(command) == 0  # the same command simply works again
    assert json.loads((run / "run.json").read_text())["status"] == "finished"


def test_resume_of_a_folder_without_a_run_says_how_to_start_it(tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    (run / ".lock").write_text("")  # what an older proleg's stopped start left
    assert main(["train", "--resume", str(run)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no training was started in it" in err
    assert f"start one with proleg train --out {run}" in err
    (run / "notes.txt").write_text("something else")
    assert main(["train", "--resume", str(run)]) == 2
    assert "not a proleg run folder (no config.toml)" in capsys.readouterr().err


def test_seeds_refused_for_a_locked_folder_leave_no_lock_in_the_others(tmp_path):
    free, taken = tmp_path / "free", tmp_path / "taken"
    with RunLock(taken):
        with pytest.raises(RunFolderLocked):
            Trainer.create(load_config(), [0, 1], [free, taken])
    _only(free)  # created by the lock, but not left holding only .lock
    _only(taken, ".lock")


# -- the run lock ------------------------------------------------------------------------------
def test_a_lock_file_removed_while_it_was_opened_is_opened_again(tmp_path, monkeypatch):
    real, calls = fcntl.flock, []

    def flock(fd, operation):  # the owner removes the file between our open and flock
        calls.append(fd)
        if len(calls) == 1:
            (tmp_path / ".lock").unlink()
        return real(fd, operation)

    monkeypatch.setattr(fcntl, "flock", flock)
    lock = RunLock(tmp_path)
    assert len(calls) == 2 and lock.held
    assert json.loads((tmp_path / ".lock").read_text())["pid"] == os.getpid()
    lock.release()
