"""Checkpoints of a training run: written atomically, checked when read.

A checkpoint is an ``.npz`` holding the weights, the learner's state, the exploration
generator's state and the episode count, plus a SHA-256 of those arrays, so a truncated or
corrupt file is detected (and named) rather than silently resumed from. Each checkpoint
has its own file (``checkpoints/episode_000025.npz``), so the one before a corrupt one is
still there.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

CHECKPOINT_DIR = "checkpoints"
_NAME = re.compile(r"episode_(\d{6,})\.npz$")


class CheckpointError(ValueError):
    """A checkpoint that cannot be used; the message names the file."""


@dataclass(frozen=True)
class Checkpoint:
    """The state of one learner after ``episode`` episodes (updates included).

    Attributes:
        episode: episodes finished.
        weights: w, shape (I', J).
        learner: the learner's state of this seed (``EpisodicReinforce.state_dict()``
            sliced to its row, or a population learner's ``seed_state``).
        rng_state: the exploration generator's ``bit_generator.state``.
        exploration_std: the per-weight σ of parameter exploration, shape (I', J), or
            None (checkpoints written before σ could adapt: the configured σ applies).
    """

    episode: int
    weights: np.ndarray
    learner: dict[str, Any]
    rng_state: dict[str, Any]
    exploration_std: np.ndarray | None = None


def _digest(arrays: dict[str, np.ndarray]) -> str:
    sha = hashlib.sha256()
    for name in sorted(arrays):
        value = np.ascontiguousarray(arrays[name])
        sha.update(name.encode())
        sha.update(str(value.dtype).encode())
        sha.update(str(value.shape).encode())
        sha.update(value.tobytes())
    return sha.hexdigest()


#: The prefix of the learner's entries in the file: ``learner_<key>`` for each key of its
#: state (REINFORCE: eligibility, steps, baseline, episodes; the population learners their
#: own, CMA-ES its pickled strategy as bytes).
LEARNER_PREFIX = "learner_"


def _learner_array(value: Any) -> np.ndarray:
    if isinstance(value, bool):
        return np.array(value)
    if isinstance(value, int):
        return np.array(value, dtype=np.int64)
    array = np.asarray(value)
    return array if array.dtype == np.uint8 else np.asarray(value, dtype=np.float64)


def _learner_value(array: np.ndarray) -> Any:
    """An entry as the learner wrote it: 0-d integers as int, 0-d floats as float."""
    if array.ndim == 0 and np.issubdtype(array.dtype, np.integer):
        return int(array)
    if array.ndim == 0 and np.issubdtype(array.dtype, np.floating):
        return float(array)
    return array


def _arrays(checkpoint: Checkpoint) -> dict[str, np.ndarray]:
    arrays = {
        "episode": np.array(checkpoint.episode),
        "weights": np.asarray(checkpoint.weights, dtype=np.float64),
        **{
            LEARNER_PREFIX + key: _learner_array(value) for key, value in checkpoint.learner.items()
        },
        "rng_state": np.array(json.dumps(checkpoint.rng_state)),
    }
    if checkpoint.exploration_std is not None:
        arrays["exploration_std"] = np.asarray(checkpoint.exploration_std, dtype=np.float64)
    return arrays


def checkpoint_path(run_dir: Path, episode: int) -> Path:
    """Where the checkpoint after ``episode`` episodes lives."""
    return Path(run_dir) / CHECKPOINT_DIR / f"episode_{episode:06d}.npz"


def save_checkpoint(run_dir: Path, checkpoint: Checkpoint) -> Path:
    """Write a checkpoint atomically: a temporary file, fsync, then a rename."""
    path = checkpoint_path(run_dir, checkpoint.episode)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = _arrays(checkpoint)
    arrays["sha256"] = np.array(_digest(arrays))
    temporary = path.with_name(path.name + ".tmp")
    with open(temporary, "wb") as handle:
        np.savez(handle, **arrays)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(temporary, path)
    return path


def load_checkpoint(path: Path) -> Checkpoint:
    """Read and verify a checkpoint.

    Raises:
        CheckpointError: the file is truncated, corrupt or incomplete.
    """
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {name: data[name] for name in data.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, KeyError) as error:
        raise CheckpointError(f"{path}: corrupt or truncated checkpoint ({error})") from None
    stored = str(arrays.pop("sha256", ""))
    if not stored or stored != _digest(arrays):
        raise CheckpointError(f"{path}: checksum mismatch, the checkpoint is corrupt")
    return Checkpoint(
        episode=int(arrays["episode"]),
        weights=arrays["weights"],
        learner={
            name[len(LEARNER_PREFIX) :]: _learner_value(value)
            for name, value in arrays.items()
            if name.startswith(LEARNER_PREFIX)
        },
        rng_state=json.loads(str(arrays["rng_state"])),
        exploration_std=arrays.get("exploration_std"),
    )


def list_checkpoints(run_dir: Path) -> list[Path]:
    """The run's checkpoint files, oldest first."""
    folder = Path(run_dir) / CHECKPOINT_DIR
    if not folder.is_dir():
        return []
    found = [(int(m.group(1)), p) for p in folder.iterdir() if (m := _NAME.search(p.name))]
    return [p for _, p in sorted(found)]
