"""Helpers shared by test modules (pytest puts this folder on ``sys.path``)."""

import hashlib
from pathlib import Path

import numpy as np

from proleg.config import Config
from proleg.control import PolicyConfig
from proleg.control.feedback import FeedbackOutput, SensoryFeedback
from proleg.formats.policy_file import load_policy
from proleg.learners import LearnerConfig
from proleg.learning.run_folder import read_metrics
from proleg.learning.trainer import Trainer


def folder_digest(folder: Path) -> str:
    """A hash of every file (names and contents) under ``folder``."""
    digest = hashlib.sha256()
    for path in sorted(p for p in folder.rglob("*") if p.is_file()):
        digest.update(str(path.relative_to(folder)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def metrics_without_wall_time(run: Path) -> list[dict]:
    """A run's metrics.csv rows without ``wall_s`` (the one column that differs between
    two bit-identical runs)."""
    rows = read_metrics(Path(run) / "metrics.csv")
    for row in rows:
        row.pop("wall_s")
    return rows


def trained_seeds(config: Config, seeds: list[int], root: Path) -> dict[int, tuple[list, list]]:
    """Train ``seeds`` in one lockstep batch under ``root/seedS``; per seed, its metrics
    (``metrics_without_wall_time``) and its final policy's weights as nested lists."""
    dirs = [Path(root) / f"seed{seed}" for seed in seeds]
    Trainer.create(config, seeds, dirs).train()
    return {
        seed: (metrics_without_wall_time(run), load_policy(run / "policy.json").weights.tolist())
        for seed, run in zip(seeds, dirs, strict=True)
    }


#: The paper's Gaussian units (eqs. 6-7): σ = 0.1 on the network's outputs. The defaults
#: are the "adaptive" learner's (parameter exploration, σ₀ 0.5); tests of eqs. 6-9 as the
#: paper states them use these.
PAPER_POLICY = PolicyConfig(exploration="output", exploration_std=0.1)

#: The paper's eq. 9 learner: α' = 0.1, b = 0, σ fixed (``--learner reinforce``).
PAPER_LEARNER = LearnerConfig(
    kind="reinforce", learning_rate=0.1, baseline="zero", std_learning_rate=0.0
)

#: ``--learner adaptive``: the learner with one episode an update (the default before ARS).
#: The tests of the run folder's plumbing (resume, interrupts, filesystem mistakes, plots)
#: train it, so that a run of a few episodes is a whole number of updates; the population
#: learners' own tests are in test_population.py.
ADAPTIVE = ["--learner", "adaptive"]


def refused(capsys, argv: list[str], *needles: str) -> str:
    """Run ``proleg argv``; check it is refused with one line containing ``needles``."""
    from proleg.shell.cli import main

    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"proleg {argv[0]}: error: "), err
    for needle in needles:
        assert needle in lines[0], err
    return lines[0]


class HeldFeedback(SensoryFeedback):
    """A high level that holds λ at ``value`` (B, width) every step."""

    def __init__(self, value):
        self.value = np.atleast_2d(np.asarray(value, dtype=np.float64))
        self.n_outputs = self.value.shape[1]

    def reset(self):
        pass

    def respond(self, contact, module_state, pitch_input=None):
        return FeedbackOutput(module_state, self.value.copy(), self.value.copy())
