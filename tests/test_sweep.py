"""Sweeps: run folders and summary, resume and retry, bad files, the Ray backend = local."""

import csv
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

import proleg
from proleg.formats.policy_file import load_policy
from proleg.learning.checkpoint import list_checkpoints
from proleg.learning.sweep import SweepListener, backends, cell_names, load_sweep, run_sweep
from proleg.shell.cli import main
from proleg.world.simulation import SimulationDiverged

SWEEP = """
[sweep]
name = "tiny"
seeds = [0, 1]

[set]
"episode.steps" = 30
"reward.flat_steps" = 100
"training.episodes" = 4
"training.checkpoint_every" = 2
# the paper's learner (--learner reinforce): the hold is of its noise on the outputs
"learner.kind" = "reinforce"
"policy.exploration" = "output"
"policy.exploration_std" = 0.1
"learner.learning_rate" = 0.1
"learner.baseline" = "zero"
"learner.std_learning_rate" = 0.0

[grid]
"policy.noise_hold_steps" = [1, 20]
"""
CELLS = ["noise_hold_steps=1", "noise_hold_steps=20"]
FOLDERS = [f"{cell}/climb__{seed}" for cell in CELLS for seed in (0, 1)]


def _write(folder: Path, text: str = SWEEP, name: str = "sweep.toml") -> Path:
    path = folder / name
    path.write_text(text)
    return path


def _metrics(run_dir: Path) -> list[dict]:
    with open(run_dir / "metrics.csv") as handle:
        rows = list(csv.DictReader(handle))
    for row in rows:
        row.pop("wall_s")
    return rows


def _same_runs(a: Path, b: Path, folders=FOLDERS) -> None:
    for folder in folders:
        assert _metrics(a / folder) == _metrics(b / folder), folder
        np.testing.assert_array_equal(
            load_policy(a / folder / "policy.json").weights,
            load_policy(b / folder / "policy.json").weights,
        )


def _statuses(out: Path) -> dict[str, str]:
    document = json.loads((out / "sweep.json").read_text())
    return {
        entry["run_dir"]: entry["status"]
        for cell in document["cells"].values()
        for entry in cell["seeds"].values()
    }


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """The tiny sweep, run once on the local backend without interruption."""
    folder = tmp_path_factory.mktemp("reference")
    out = folder / "out"
    result = run_sweep(load_sweep(_write(folder)), out, evaluate=False)
    assert [o.status for o in result.outcomes] == ["finished"] * 4
    return out


def test_cli_sweep_writes_run_folders_and_summary_and_rerun_skips(
    tmp_path, capsys, reference, monkeypatch
):
    out = tmp_path / "out"
    monkeypatch.setenv("COLUMNS", "160")  # (at 80 the long cell names fold; numbers never do)
    assert main(["sweep", str(_write(tmp_path)), "--out", str(out)]) == 0
    printed = capsys.readouterr()
    assert "noise_hold_steps=20" in printed.out  # the summary table
    assert printed.err.count("finished noise_hold_steps=") == 4
    for folder in FOLDERS:
        run = out / folder
        assert {p.name for p in run.iterdir()} >= {
            "config.toml",
            "run.json",
            "metrics.csv",
            "policy.json",
            "checkpoints",
        }
        info = json.loads((run / "run.json").read_text())
        assert info["status"] == "finished" and info["episodes_done"] == 4
        assert len(_metrics(run)) == 4
    _same_runs(out, reference)  # the same sweep gives the same runs
    assert _metrics(out / FOLDERS[0]) != _metrics(out / FOLDERS[2])  # the cells differ
    assert set(_statuses(out).values()) == {"finished"}
    assert json.loads((out / "cells.json").read_text())[CELLS[1]]["values"] == {
        "policy.noise_hold_steps": 20
    }
    with open(out / "summary.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert [r["cell"] for r in rows] == CELLS
    assert [r["finished"] for r in rows] == ["2", "2"]
    assert rows[0]["policy.noise_hold_steps"] == "1"
    summary = json.loads((out / "summary.json").read_text())
    seeds = summary["cells"][1]["seed_results"]
    assert [s["episodes_done"] for s in seeds] == [4, 4]
    assert all(isinstance(s["final_reward"], float) for s in seeds)
    assert all(isinstance(s["policy_reward"], float) for s in seeds)
    assert all((out / cell / "learning_curve.png").stat().st_size > 0 for cell in CELLS)

    stamps = {f: (out / f / "metrics.csv").stat().st_mtime_ns for f in FOLDERS}
    assert main(["sweep", str(_write(tmp_path)), "--out", str(out), "--quiet"]) == 0
    assert "4 of 4 runs finished before" not in capsys.readouterr().err  # --quiet
    assert stamps == {f: (out / f / "metrics.csv").stat().st_mtime_ns for f in FOLDERS}


def test_failed_cell_is_recorded_and_a_rerun_retries_only_it(tmp_path, monkeypatch, reference):
    real = backends.train_batch

    def diverging(config, seeds, run_dirs, state, nthread=None, progress=None, warn=None):
        def progress_then_diverge(report):
            if report.episode == 3:
                raise SimulationDiverged(f"MuJoCo warning in world 0 (seed {seeds[0]}) (test)")

        broken = run_dirs[0].parent.name == CELLS[1]
        callback = progress_then_diverge if broken else progress
        return real(config, seeds, run_dirs, state, nthread, callback, warn)

    monkeypatch.setattr(backends, "train_batch", diverging)
    out = tmp_path / "out"
    warnings = []
    listener = SweepListener()
    listener.warn = warnings.append
    result = run_sweep(load_sweep(_write(tmp_path)), out, listener=listener, evaluate=False)
    assert [(o.cell, o.status) for o in result.outcomes] == [
        (CELLS[0], "finished"),
        (CELLS[0], "finished"),
        (CELLS[1], "failed"),  # the lockstep batch failed, then each seed alone
        (CELLS[1], "failed"),
    ]
    assert "one by one" in warnings[0]
    assert "SimulationDiverged" in result.failed[0].error
    assert _statuses(out) == dict(zip(FOLDERS, ["finished"] * 2 + ["failed"] * 2, strict=True))
    assert json.loads((out / FOLDERS[3] / "run.json").read_text())["status"] == "failed"
    summary = result.cells[1]
    assert len(summary.failed) == 2 and summary.final_reward is None
    assert "seed 1: SimulationDiverged" in summary.row()["errors"]
    assert main(["sweep", str(_write(tmp_path)), "--out", str(out), "--quiet"]) == 1

    monkeypatch.setattr(backends, "train_batch", real)
    stamps = [(out / f / "metrics.csv").stat().st_mtime_ns for f in FOLDERS[:2]]
    again = run_sweep(load_sweep(_write(tmp_path)), out, evaluate=False)
    assert [(o.cell, o.status) for o in again.outcomes] == [
        (CELLS[0], "skipped"),
        (CELLS[0], "skipped"),
        (CELLS[1], "finished"),
        (CELLS[1], "finished"),
    ]
    assert stamps == [(out / f / "metrics.csv").stat().st_mtime_ns for f in FOLDERS[:2]]
    _same_runs(out, reference)


def test_crashed_seed_resumes_from_its_checkpoint(tmp_path, reference):
    out = tmp_path / "out"
    shutil.copytree(reference, out)
    crashed = out / FOLDERS[1]
    info = json.loads((crashed / "run.json").read_text())
    info.update(status="running", episodes_done=3)
    (crashed / "run.json").write_text(json.dumps(info))
    (crashed / "policy.json").unlink()
    newest = list_checkpoints(crashed)[-1]
    newest.write_bytes(newest.read_bytes()[:100])  # a crash while writing it
    stamp = (out / FOLDERS[0] / "metrics.csv").stat().st_mtime_ns
    warnings = []
    listener = SweepListener()
    listener.warn = warnings.append
    result = run_sweep(load_sweep(_write(tmp_path)), out, listener=listener, evaluate=False)
    assert [o.status for o in result.outcomes] == ["skipped"] * 3 + ["finished"]
    assert newest.name in warnings[0]
    assert (out / FOLDERS[0] / "metrics.csv").stat().st_mtime_ns == stamp
    _same_runs(out, reference)


def test_interrupt_marks_the_sweep_interrupted(tmp_path, monkeypatch):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(backends, "train_batch", interrupted)
    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        run_sweep(load_sweep(_write(tmp_path)), out)
    assert set(_statuses(out).values()) == {"interrupted"}
    assert main(["sweep", str(_write(tmp_path)), "--out", str(out), "--quiet"]) == 130


@pytest.mark.parametrize(
    ("change", "named"),
    [
        (("[sweep]", "[sweep]\nseed = 3"), "sweep.seed' (did you mean 'sweep.seeds'?)"),
        (("[set]", "[sets]"), "unknown table 'sets'"),
        (("[grid]\n", '[grid]\n"policy.noise_hold" = [1, 2]\n'), "policy.noise_hold"),
        (("[1, 20]", "[0, 20]"), "[grid] 'policy.noise_hold_steps' = 0"),
        (("[1, 20]", "20"), "'policy.noise_hold_steps' must be a non-empty list"),
        (("[1, 20]", "[20, 20]"), "'policy.noise_hold_steps' lists a value twice"),
        (("[grid]\n", '[grid]\n"training.seed" = [1, 2]\n'), "'training.seed'"),
        (("seeds = [0, 1]", 'seeds = "3-1"'), "sweep.seeds"),
        (('"training.episodes" = 4', '"training.episodes" = "4"'), "training.episodes"),
        (('"training.episodes" = 4', '"policy.noise_hold_steps" = 4'), "in both [set] and [grid]"),
        (('name = "tiny"', 'name = "../up"'), "sweep.name"),
        (('name = "tiny"', 'name = "tiny"\nbackend = "slurm"'), "sweep.backend"),
        (('name = "tiny"', 'name = "tiny"\naddress = "auto"'), "sweep.address"),
        (
            ("[sweep]", "[sweep]\nscenario = 'nowhere'"),
            "sweep.scenario: unknown scenario 'nowhere'",
        ),
    ],
)
def test_bad_sweep_files_exit_2_naming_the_key(tmp_path, capsys, change, named):
    path = _write(tmp_path, SWEEP.replace(*change, 1))
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    error = capsys.readouterr().err.strip()
    assert named in error and str(path) in error and "\n" not in error
    assert not (tmp_path / "out").exists()  # refused before anything ran


def test_refusals_of_backend_and_changed_sweep(tmp_path, capsys, monkeypatch, reference):
    path = _write(tmp_path)
    assert main(["sweep", str(path), "--address", "auto", "--out", str(tmp_path / "x")]) == 2
    assert "--backend ray" in capsys.readouterr().err
    monkeypatch.setitem(sys.modules, "ray", None)  # as if Ray were not installed
    assert main(["sweep", str(path), "--backend", "ray", "--out", str(tmp_path / "x")]) == 2
    assert 'pip install "proleg[ray]"' in capsys.readouterr().err
    out = tmp_path / "out"
    shutil.copytree(reference, out)
    changed = _write(tmp_path, SWEEP.replace('"episode.steps" = 30', '"episode.steps" = 31'))
    assert main(["sweep", str(changed), "--out", str(out)]) == 2
    assert "another configuration" in capsys.readouterr().err


def test_cell_names():
    assert cell_names([], [()]) == ["base"]
    assert cell_names(["policy.a", "learner.b"], [(1, "x y"), (2.5, True)]) == [
        "a=1,b=x_y",
        "a=2.5,b=true",
    ]
    assert cell_names(["policy.a", "learner.a"], [(1, 2)]) == ["policy.a=1,learner.a=2"]
    assert cell_names(["s.k"], [("a/b",), ("a_b",)]) == ["cell_00", "cell_01"]  # would collide
    empty = load_sweep(_write(Path(tempfile.mkdtemp()), SWEEP.split("[grid]")[0]))
    assert [c.name for c in empty.cells] == ["base"]


def test_ray_backend_writes_the_local_backends_run_folders(tmp_path, monkeypatch, reference):
    ray = pytest.importorskip("ray", reason="Ray is not installed (pip install 'proleg[ray]')")
    source = str(Path(proleg.__file__).parents[1])  # the workers import this proleg
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([source, os.environ.get("PYTHONPATH", "")]))
    temp = tempfile.mkdtemp(prefix="ray", dir="/tmp")  # short: Ray's socket paths are limited
    try:
        ray.init(num_cpus=2, include_dashboard=False, _temp_dir=temp, logging_level="ERROR")
        out = tmp_path / "out"
        result = run_sweep(load_sweep(_write(tmp_path)), out, backend="ray", evaluate=False)
        assert sorted(o.status for o in result.outcomes) == ["finished"] * 4
        assert json.loads((out / "sweep.json").read_text())["backend"] == "ray"
        _same_runs(out, reference)
        again = run_sweep(load_sweep(_write(tmp_path)), out, backend="ray", evaluate=False)
        assert [o.status for o in again.outcomes] == ["skipped"] * 4
    finally:
        ray.shutdown()
        shutil.rmtree(temp, ignore_errors=True)


def test_probe_of_a_ray_address_with_nothing_listening_fails_fast():
    import socket
    import time

    with socket.socket() as free:  # a port on which nothing listens once this closes
        free.bind(("127.0.0.1", 0))
        port = free.getsockname()[1]
    tick = time.perf_counter()
    with pytest.raises(backends.SweepError, match=f"127.0.0.1:{port}: Connection refused"):
        backends.probe_address(f"127.0.0.1:{port}")
    with pytest.raises(backends.SweepError, match="cannot reach a Ray cluster"):
        backends.probe_address(f"ray://127.0.0.1:{port}")
    assert time.perf_counter() - tick < backends.PROBE_TIMEOUT_S
    backends.probe_address("auto")  # left to Ray
    with socket.socket() as server:  # something listens: the probe passes
        server.bind(("127.0.0.1", 0))
        server.listen()
        backends.probe_address(f"127.0.0.1:{server.getsockname()[1]}")
