"""Training over perturbed starts: ``training.start_spread_m`` (a lever of issue 27).

Each update's episodes start shifted along x by one draw per seed and update, the same for
the update's candidates; the draws depend on (seed, update) alone, so a seed alone, a
lockstep batch, worker processes and a resumed run train the same bits, and 0 (the
default) leaves every run as it was.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from helpers import trained_seeds
from proleg.config import MAX_START_SPREAD_M, load_config
from proleg.learning.trainer import start_shifts_m
from proleg.world.episode import EpisodeRunner

#: two updates of ARS's 8 candidates on short episodes: a few seconds
TINY = ["training.episodes=16", "episode.steps=60", "reward.flat_steps=40"]


def _train(tmp: Path, name: str, seeds: list[int], overrides: list[str]) -> dict:
    return trained_seeds(load_config("climb", None, [*TINY, *overrides]), seeds, tmp / name)


def test_the_shifts_are_uniform_in_the_spread_and_depend_on_seed_and_update_alone():
    a = start_shifts_m(0.1, [0, 1, 2], 1)
    assert a.shape == (3,) and np.all(np.abs(a) <= 0.1)
    assert len(set(a.tolist())) == 3  # one draw per seed
    assert start_shifts_m(0.1, [2], 1)[0] == a[2]  # a seed alone draws what it draws in a batch
    assert not np.array_equal(start_shifts_m(0.1, [0, 1, 2], 9), a)  # the next update
    many = np.concatenate([start_shifts_m(0.2, range(50), k) for k in range(1, 41)])
    assert many.min() < -0.15 and many.max() > 0.15 and abs(many.mean()) < 0.02


def test_a_spread_changes_training_and_zero_is_the_nominal_start(tmp_path):
    nominal = _train(tmp_path, "nominal", [0], [])
    zero = _train(tmp_path, "zero", [0], ["training.start_spread_m=0.0"])
    spread = _train(tmp_path, "spread", [0], ["training.start_spread_m=0.1"])
    assert zero == nominal
    assert spread[0][0] != nominal[0][0]  # other starts, other rewards


def test_the_candidates_of_an_update_share_their_seeds_start(tmp_path, monkeypatch):
    seen = []
    run_lanes = EpisodeRunner.run_lanes

    def spy(self, build, steps=None, flat_speed_m_per_s=None, start_shift_m=None):
        seen.append(None if start_shift_m is None else np.array(start_shift_m))
        return run_lanes(self, build, steps, flat_speed_m_per_s, start_shift_m)

    monkeypatch.setattr(EpisodeRunner, "run_lanes", spy)
    _train(tmp_path, "spy", [0, 1], ["training.start_spread_m=0.1"])
    assert len(seen) == 2  # two updates of 8 candidates
    for update, shifts in enumerate(seen):
        expected = np.repeat(start_shifts_m(0.1, [0, 1], 8 * update + 1), 8)
        assert np.array_equal(shifts, expected)
    assert not np.array_equal(seen[0], seen[1])


def test_a_seed_alone_a_batch_and_worker_processes_train_the_same_bits(tmp_path):
    spread = ["training.start_spread_m=0.1"]
    batch = _train(tmp_path, "batch", [0, 1], spread)
    alone = _train(tmp_path, "alone", [1], spread)
    assert alone[1] == batch[1]
    workers = ['training.population_backend="processes"', "training.population_workers=2"]
    assert _train(tmp_path, "processes", [0, 1], [*spread, *workers]) == batch


def test_the_reinforce_learner_trains_over_perturbed_starts_too(tmp_path):
    adaptive = ['learner.kind="reinforce"', "training.episodes=3"]
    nominal = _train(tmp_path, "nominal", [0], adaptive)
    spread = _train(tmp_path, "spread", [0], [*adaptive, "training.start_spread_m=0.2"])
    assert spread[0][0] != nominal[0][0]


@pytest.mark.parametrize("value", ["-0.01", f"{MAX_START_SPREAD_M + 0.01}", "nan"])
def test_a_spread_outside_its_range_is_refused_naming_the_key(value):
    with pytest.raises(ValueError, match="training.start_spread_m must be in 0..0.25"):
        load_config("climb", None, [f"training.start_spread_m={value}"])
