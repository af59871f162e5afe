"""Golden runs: short recorded trainings that any change must reproduce bit for bit.

Each golden file under ``tests/golden/`` holds, for one configuration, the metrics of every
episode and the final weights of two seeds trained in lockstep, with the numpy and MuJoCo
versions that recorded them. A refactor that changes a single bit of a result fails here.
Other numpy or MuJoCo versions may round differently: there the test is skipped with a
message that says so and names the command that records the files anew:

    python tests/test_golden.py --record [CASE ...]

In the locked environment (``requirements/lock.txt``) CI sets ``PROLEG_REQUIRE_GOLDEN=1``,
which turns that skip into a failure: there the golden runs must execute.

The files were recorded anew when the world changed on purpose (issue 11: servo armature
3e-3 kg·m² by default), and under the lock (issue 25: MuJoCo 4.2.0, numpy 2.4.6, with eq.
1's phase reduced mod T, which changes the last bits of every joint target after one
period); ``world_v1.json`` is the earlier ``paper.json``, recorded before
that change, and keeps the previous world (``examples/world_v1.toml``) checked bit for bit.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
from pathlib import Path

import mujoco
import numpy as np
import pytest

from proleg.config import load_config
from proleg.formats.policy_file import load_policy
from proleg.learning.run_folder import read_metrics
from proleg.learning.trainer import Trainer

GOLDEN = Path(__file__).parent / "golden"
EXAMPLES = Path(__file__).parents[1] / "examples"
RECORD = "python tests/test_golden.py --record"
SHORT = [
    "training.episodes=4",
    "episode.steps=300",
    "training.checkpoint_every=2",
    "reward.flat_steps=200",
]
#: The paper's learner (eq. 9 as published), which the default was until issue 12.
PAPER_LEARNER = [
    'learner.kind="reinforce"',
    'policy.exploration="output"',
    "policy.exploration_std=0.1",
    "learner.learning_rate=0.1",
    'learner.baseline="zero"',
    "learner.std_learning_rate=0.0",
]
#: name -> (config file or None, overrides)
CASES: dict[str, tuple[str | None, list[str]]] = {
    # the paper's learner: first recorded when it was the default, before issue 12
    "paper": ("paper_learner.toml", SHORT),
    "adaptive": ("adaptive_exploration.toml", [*SHORT, "training.episodes_per_update=2"]),
    # the adaptive learner with one update per episode: the default from issue 12's first
    # comparison until ARS (recorded then as default.json; the same bits)
    "adaptive_per_episode": ("adaptive_exploration.toml", SHORT),
    # the default learner, ARS: 8 episodes = one update of 8 candidates per seed
    "default": (None, [*SHORT[1:], "training.episodes=8"]),
    # the world before issue 11 (no servo armature): first recorded by the code before it,
    # which this code reproduced bit for bit until the lock (issue 25) recorded it anew
    "world_v1": ("world_v1.toml", [*SHORT, *PAPER_LEARNER]),
}
SEEDS = [0, 1]
#: Set by ``.ci/run`` in the locked environment: a golden run that cannot execute fails.
REQUIRE_GOLDEN = os.environ.get("PROLEG_REQUIRE_GOLDEN") == "1"


def versions() -> dict[str, str]:
    """The versions that decide the bits."""
    return {"numpy": np.__version__, "mujoco": mujoco.__version__}


def golden_run(name: str) -> dict:
    """Train case ``name`` for both seeds in lockstep; metrics and weights as plain data."""
    config_file, overrides = CASES[name]
    config = load_config("climb", EXAMPLES / config_file if config_file else None, overrides)
    with tempfile.TemporaryDirectory() as folder:
        dirs = [Path(folder) / f"seed{seed}" for seed in SEEDS]
        Trainer.create(config, SEEDS, dirs).train()
        seeds = {}
        for seed, run_dir in zip(SEEDS, dirs, strict=True):
            rows = read_metrics(run_dir / "metrics.csv")
            for row in rows:
                row.pop("wall_s")
            weights = load_policy(run_dir / "policy.json").weights
            seeds[str(seed)] = {"metrics": rows, "weights": [float(w) for w in weights.flat]}
    return {"versions": versions(), "config_file": config_file, "overrides": overrides, **seeds}


@pytest.mark.parametrize("name", sorted(CASES))
def test_training_reproduces_the_golden_run(name):
    path = GOLDEN / f"{name}.json"
    assert path.is_file(), f"{path} is missing; record it with: {RECORD}"
    golden = json.loads(path.read_text())
    if golden["versions"] != versions():
        message = (
            f"{path.name} was recorded with {golden['versions']}, this is {versions()}: "
            f"results may differ in the last bits; record anew with: {RECORD}"
        )
        if REQUIRE_GOLDEN:
            pytest.fail(f"PROLEG_REQUIRE_GOLDEN=1: {message}")
        pytest.skip(message)
    run = golden_run(name)
    for seed in map(str, SEEDS):
        assert run[seed]["metrics"] == golden[seed]["metrics"], f"seed {seed}: metrics differ"
        assert run[seed]["weights"] == golden[seed]["weights"], f"seed {seed}: weights differ"


def test_the_golden_runs_learn_something():
    """The recorded runs are no degenerate zeros: rewards vary and weights moved."""
    for name in CASES:
        golden = json.loads((GOLDEN / f"{name}.json").read_text())
        for seed in map(str, SEEDS):
            rewards = {row["reward"] for row in golden[seed]["metrics"]}
            assert len(rewards) == len(golden[seed]["metrics"]) > 1
        assert golden["0"]["weights"] != golden["1"]["weights"]


if __name__ == "__main__":
    if sys.argv[1:2] != ["--record"] or not set(sys.argv[2:]) <= set(CASES):
        sys.exit(f"usage: {RECORD} [{' '.join(sorted(CASES))}]")
    GOLDEN.mkdir(exist_ok=True)
    for case in sys.argv[2:] or sorted(CASES):
        target = GOLDEN / f"{case}.json"
        target.write_text(json.dumps(golden_run(case), indent=1) + "\n")
        print(f"wrote {target}")
