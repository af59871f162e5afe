"""A population's episodes in worker processes or Ray actors give the lanes' bits (issue 29).

``training.population_backend = "processes"`` (and ``"ray"``) runs the candidates of an
update in workers instead of threads of one process; the metrics and the final policy of
a short run must equal those of the lanes to the last bit.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import pytest

from helpers import trained_seeds
from proleg.config import load_config

#: a few seconds: two updates of ARS's 8 candidates, two seeds (16 worlds an update)
TINY = ["training.episodes=16", "episode.steps=60", "reward.flat_steps=40"]
SEEDS = [0, 1]


def _train(tmp: Path, name: str, overrides: list[str]) -> dict[int, tuple[list, list]]:
    return trained_seeds(load_config("climb", None, [*TINY, *overrides]), SEEDS, tmp / name)


@pytest.mark.parametrize("learner", ["ars", "pgpe"])
def test_two_worker_processes_give_the_lanes_bits(tmp_path, learner):
    kind = [f'learner.kind="{learner}"']
    lanes = _train(tmp_path, "lanes", kind)
    workers = ['training.population_backend="processes"', "training.population_workers=2"]
    processes = _train(tmp_path, "processes", [*kind, *workers])
    assert processes == lanes
    assert len(lanes[0][0]) == 16 and lanes[0][1] != lanes[1][1]


def test_ray_actors_on_a_local_head_give_the_lanes_bits(tmp_path):
    ray = pytest.importorskip("ray", reason="Ray is not installed (pip install 'proleg[ray]')")
    lanes = _train(tmp_path, "lanes", [])
    temp = tempfile.mkdtemp(prefix="ray", dir="/tmp")  # short: Ray's socket paths are limited
    try:
        ray.init(
            num_cpus=2,
            include_dashboard=False,
            _node_ip_address="127.0.0.1",  # a head on loopback
            _temp_dir=temp,
            logging_level="ERROR",
        )
        actors = ['training.population_backend="ray"', "training.population_workers=2"]
        assert _train(tmp_path, "ray", actors) == lanes
    finally:
        ray.shutdown()


def test_an_unknown_backend_or_worker_count_is_refused():
    with pytest.raises(ValueError, match="training.population_backend must be one of"):
        load_config("climb", None, ['training.population_backend="threads"'])
    with pytest.raises(ValueError, match="training.population_workers must be >= 0"):
        load_config("climb", None, ["training.population_workers=-1"])
