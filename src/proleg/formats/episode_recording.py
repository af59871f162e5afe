"""An episode on disk: one world's pose at every control step, with what the controller saw.

``proleg run --record FILE`` writes one, ``proleg view FILE`` plays it back (MuJoCo Studio's
web viewer, its timeline to scrub). A recording is a compressed ``.npz`` of plain arrays
(no pickles), so that numpy alone reads it:

- ``qpos``: the world's generalised positions, (steps + 1, nq): frame 0 is the initial pose,
  frame t the pose after control step t.
- ``time_s``: the simulated time of each frame, (steps + 1,).
- ``module_state``: S of eq. 3 that control step t ran on, (steps, I).
- ``sensory_input``: λ of eq. 4 (the network's outputs) of control step t, (steps, J K).
- ``speed_term``, ``touch_term``: control step t's share of eq. 10, (steps,):
  η Δx_t / (n dt v0) and (1 - η) mean_i S_(i,t) / n; summed over the steps they give the
  episode's terms (up to rounding).
- ``meta``: one JSON string: the format and its version, the resolved configuration as
  TOML (to build the same world again), the controller, the episode's eq. 10 result, and
  the versions of Python, numpy, MuJoCo and proleg that computed it.
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from proleg.formats.atomic_write import atomic_output

#: What ``meta["format"]`` says in every recording.
FORMAT = "proleg-episode-recording"
#: The layout written; a file with a newer one is refused.
FORMAT_VERSION = 1

_ARRAYS = ("qpos", "time_s", "module_state", "sensory_input", "speed_term", "touch_term")


class RecordingError(ValueError):
    """A file that is not a readable episode recording (the message names it, one line)."""


@dataclass(frozen=True)
class EpisodeRecording:
    """One world's episode, frame by frame (see the module docstring for the arrays).

    Attributes:
        qpos: generalised positions per frame, (steps + 1, nq).
        time_s: simulated time per frame, seconds, (steps + 1,).
        module_state: S per control step, (steps, I).
        sensory_input: λ per control step, (steps, J K).
        speed_term: η Δx_t / (n dt v0) per control step, (steps,).
        touch_term: (1 - η) mean_i S_(i,t) / n per control step, (steps,).
        config_toml: the resolved configuration the episode ran on.
        controller: what controlled the robot (a reference controller's name, a policy
            file, or a run folder's episode).
        result: the episode's eq. 10 result (``EpisodeResult.as_dict()``).
        versions: the versions that computed it (``proleg.learning.run_folder.versions``).
    """

    qpos: np.ndarray
    time_s: np.ndarray
    module_state: np.ndarray
    sensory_input: np.ndarray
    speed_term: np.ndarray
    touch_term: np.ndarray
    config_toml: str
    controller: str
    result: dict[str, Any] = field(default_factory=dict)
    versions: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        steps = len(self.module_state)
        if steps < 1:
            raise RecordingError("a recording holds at least one control step")
        if self.qpos.ndim != 2 or len(self.qpos) != steps + 1:
            raise RecordingError(
                f"qpos has shape {self.qpos.shape}, not ({steps + 1}, nq) for {steps} steps"
            )
        if self.time_s.shape != (steps + 1,):
            raise RecordingError(f"time_s has shape {self.time_s.shape}, not ({steps + 1},)")
        for name in ("sensory_input", "speed_term", "touch_term"):
            if len(getattr(self, name)) != steps:
                raise RecordingError(f"{name} has {len(getattr(self, name))} rows, not {steps}")
        for name in _ARRAYS:
            if not np.all(np.isfinite(getattr(self, name))):
                raise RecordingError(f"{name} holds values that are not finite")

    @property
    def steps(self) -> int:
        """Control steps recorded."""
        return len(self.module_state)

    def save(self, path: str | Path) -> Path:
        """Write the recording to ``path`` (compressed ``.npz``), whole or not at all."""
        meta = {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "config_toml": self.config_toml,
            "controller": self.controller,
            "result": self.result,
            "versions": self.versions,
        }
        arrays = {name: np.asarray(getattr(self, name), dtype=np.float64) for name in _ARRAYS}
        with atomic_output(path) as temporary, open(temporary, "wb") as handle:
            np.savez_compressed(handle, meta=np.array(json.dumps(meta)), **arrays)
        return Path(path)


def load_recording(path: str | Path) -> EpisodeRecording:
    """Read a recording written by ``EpisodeRecording.save``.

    Raises:
        RecordingError: the file is missing, not an ``.npz``, not a recording, of a newer
            format, or inconsistent (one line naming the file).
    """
    path = Path(path)
    if path.is_file() and not zipfile.is_zipfile(path):
        raise RecordingError(
            f"{path}: not a .npz file (a recording is written by proleg run --record)"
        )
    try:
        with np.load(path, allow_pickle=False) as npz:
            missing = [name for name in ("meta", *_ARRAYS) if name not in npz.files]
            if missing:
                raise RecordingError(
                    f"{path}: not a proleg episode recording (no {', '.join(missing)})"
                )
            meta = json.loads(str(npz["meta"]))
            arrays = {name: np.array(npz[name], dtype=np.float64) for name in _ARRAYS}
    except RecordingError:
        raise
    except FileNotFoundError:
        raise RecordingError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise RecordingError(f"{path}: a folder, not a recording") from None
    except (OSError, ValueError, zipfile.BadZipFile, json.JSONDecodeError) as error:
        reason = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise RecordingError(f"{path}: not a readable .npz recording ({reason})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise RecordingError(f"{path}: not a proleg episode recording")
    version = meta.get("format_version")
    if not isinstance(version, int) or version > FORMAT_VERSION:
        raise RecordingError(
            f"{path}: recording format {version!r}, newer than this proleg's {FORMAT_VERSION}"
        )
    try:
        return EpisodeRecording(
            **arrays,
            config_toml=str(meta["config_toml"]),
            controller=str(meta.get("controller", "?")),
            result=dict(meta.get("result", {})),
            versions=dict(meta.get("versions", {})),
        )
    except (KeyError, TypeError) as error:
        raise RecordingError(f"{path}: incomplete recording ({error})") from None
    except RecordingError as error:
        raise RecordingError(f"{path}: {error}") from None
