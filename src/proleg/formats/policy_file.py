"""Trained weights on disk, with the controller parameters they were trained with.

A policy file is JSON, readable without MuJoCo (``n_outputs`` is J per target of
``controller.feedback``: J K; a file written before the key existed is ``["offset"]``)::

    {"format": "proleg-policy", "format_version": 1,
     "n_inputs": 7, "n_outputs": 6, "weights": [[...], ...],   # (I [+1 bias], J K)
     "policy": {...PolicyConfig...}, "controller": {...ControllerConfig...},
     "metadata": {...free-form: scenario, seed, episodes...}}
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from proleg.control.controller import ControllerConfig
from proleg.control.policy import PolicyConfig
from proleg.formats.atomic_write import write_text_atomically

FORMAT = "proleg-policy"
FORMAT_VERSION = 1


class PolicyFileError(ValueError):
    """A policy file that cannot be used; the message names the file and the problem."""


@dataclass(frozen=True)
class PolicyFile:
    """The content of a policy file.

    Attributes:
        weights: w, shape (I [+1], J).
        policy: σ and the bias flag.
        controller: the Table II parameters the weights were trained with.
        metadata: free-form JSON-able information (scenario, seed, episodes, ...).
    """

    weights: np.ndarray
    policy: PolicyConfig = PolicyConfig()
    controller: ControllerConfig = ControllerConfig()
    metadata: dict[str, Any] = field(default_factory=dict)

    @property
    def n_inputs(self) -> int:
        """The network's inputs (I per name of ``policy.inputs``; the bias unit not counted)."""
        return int(self.weights.shape[0]) - int(self.policy.use_bias)

    @property
    def n_modules(self) -> int:
        """Touch pads I: the network's inputs over the number of ``policy.inputs``."""
        return self.n_inputs // len(self.policy.input_names)

    @property
    def n_outputs(self) -> int:
        """Outputs J."""
        return int(self.weights.shape[1])


def save_policy(path: str | os.PathLike[str], policy_file: PolicyFile) -> Path:
    """Write ``policy_file`` to ``path`` atomically (a temporary file, then a rename)."""
    path = Path(path)
    weights = np.asarray(policy_file.weights, dtype=np.float64)
    if weights.ndim != 2:
        raise ValueError(f"weights must have shape (inputs, outputs), got {weights.shape}")
    document = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "n_inputs": policy_file.n_inputs,
        "n_outputs": policy_file.n_outputs,
        "weights": weights.tolist(),
        "policy": asdict(policy_file.policy),
        "controller": asdict(policy_file.controller),
        "metadata": policy_file.metadata,
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_text_atomically(path, json.dumps(document, indent=1) + "\n")


def _section(path: Path, document: dict[str, Any], name: str, cls: type) -> Any:
    values = document.get(name, {})
    if not isinstance(values, dict):
        raise PolicyFileError(f"{path}: '{name}' must be a table")
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise PolicyFileError(f"{path}: unknown key '{name}.{unknown[0]}'")
    try:
        return cls(**values)
    except (TypeError, ValueError) as error:
        raise PolicyFileError(f"{path}: {error}") from None


def load_policy(path: str | os.PathLike[str]) -> PolicyFile:
    """Read a policy file, checking its format, version and shapes.

    Raises:
        PolicyFileError: the file is missing, truncated, of another format or version, or
            its weights do not match its declared shape.
    """
    path = Path(path)
    try:
        document = json.loads(path.read_text())
    except FileNotFoundError:
        raise PolicyFileError(f"{path}: no such policy file") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise PolicyFileError(f"{path}: not a policy file or truncated ({error})") from None
    if not isinstance(document, dict) or document.get("format") != FORMAT:
        raise PolicyFileError(f"{path}: not a proleg policy file (no 'format': '{FORMAT}')")
    version = document.get("format_version")
    if version != FORMAT_VERSION:
        raise PolicyFileError(
            f"{path}: format_version {version!r} is not supported (this proleg reads "
            f"{FORMAT_VERSION})"
        )
    policy = _section(path, document, "policy", PolicyConfig)
    controller = _section(path, document, "controller", ControllerConfig)
    try:
        weights = np.asarray(document["weights"], dtype=np.float64)
        n_inputs, n_outputs = int(document["n_inputs"]), int(document["n_outputs"])
    except (KeyError, TypeError, ValueError) as error:
        raise PolicyFileError(f"{path}: weights missing or malformed ({error})") from None
    expected = (n_inputs + int(policy.use_bias), n_outputs)
    if weights.shape != expected:
        raise PolicyFileError(
            f"{path}: weights have shape {weights.shape}, expected {expected} "
            f"(n_inputs={n_inputs}, n_outputs={n_outputs}, use_bias={policy.use_bias})"
        )
    if not np.all(np.isfinite(weights)):
        i, j = np.argwhere(~np.isfinite(weights))[0]
        raise PolicyFileError(
            f"{path}: weights contain NaN or infinite values (weights[{i}][{j}] = {weights[i, j]})"
        )
    names = policy.input_names
    if n_inputs % len(names):
        raise PolicyFileError(
            f"{path}: {n_inputs} inputs are not I per name of policy.inputs {list(names)}"
        )
    targets = controller.feedback  # a file without the key: ["offset"], the paper's
    if n_outputs % len(targets):
        raise PolicyFileError(
            f"{path}: {n_outputs} outputs are not J per target of controller.feedback "
            f"{list(targets)}"
        )
    metadata = document.get("metadata", {})
    if not isinstance(metadata, dict):
        raise PolicyFileError(f"{path}: 'metadata' must be a table")
    return PolicyFile(weights, policy, controller, metadata)
