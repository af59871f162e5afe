"""The controller as JSON: the weights, every constant and the step, for any other language.

The document (``format`` "proleg-controller", ``format_version`` 1)::

    {"format": "proleg-controller", "format_version": 1,
     "n_pads": I, "n_joints": J, "n_inputs": I',
     "inputs": "module_state" | "contact" | "loss_of_touch", "use_bias": bool,
     "weights": [[...], ...],                 # (I', J): row i input unit i, column j joint j
     "constants": {"touch_threshold_n", "window_steps", "adapter_gain", "period_steps",
                   "angular_rate_rad_per_step", "amplitude_rad": [J], "joint_phase_rad": [J],
                   "control_step_s" (null where unknown)},
     "step": ["...", ...],                    # the control step, one line per operation
     "test_vectors": {"pad_forces_n": [[...] x steps], "joint_targets_rad": [[...] x steps]},
     "trained_with": {"policy": {...}, "controller": {...}}, "source": {...}}

``test_vectors`` are ``proleg.control``'s joint targets for synthetic pad forces from step 0
(pads touching, free for longer and shorter than the filter's window, exactly at Θ): an
implementation is right when it reproduces them (within 1e-12 rad in double).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from proleg import __version__
from proleg.export.model import ExportModel, reference_joint_targets, synthetic_pad_forces
from proleg.formats.policy_file import PolicyFile

FORMAT = "proleg-controller"
FORMAT_VERSION = 1
DOCUMENT_NAME = "proleg_controller.json"
#: Control steps of the test vectors: several filter windows.
TEST_VECTOR_STEPS = 120

STEP = [
    "state: p = 0 (phase step), c_i = 0 per pad (steps since touch), Omega_j = 0 per joint",
    "eq. 2: s_i = 1 if pad_forces_n[i] > touch_threshold_n else 0 (strictly greater)",
    "eq. 3: c_i = 0 if s_i else min(c_i + 1, window_steps + 1); S_i = 1 if c_i <= window_steps "
    "else 0",
    "network input x_i = S_i ('module_state'), s_i ('contact') or 1 - S_i ('loss_of_touch'); "
    "x_I = 1 when use_bias",
    "eq. 5: y_j = tanh(sum_i x_i * weights[i][j]); eq. 7 without the Gaussian unit: "
    "lambda_j = min(1, max(-1, y_j))",
    "eq. 4: Omega_j = Omega_j + adapter_gain * (amplitude_rad[j] * lambda_j - Omega_j)",
    "eq. 1: joint_targets_rad[j] = amplitude_rad[j] * sin(p * angular_rate_rad_per_step + "
    "joint_phase_rad[j]) + Omega_j",
    "p = (p + 1) mod period_steps",
]


def json_document(model: ExportModel, policy_file: PolicyFile) -> dict[str, Any]:
    """The JSON export of ``model`` (with test vectors computed from ``policy_file``)."""
    forces = synthetic_pad_forces(
        TEST_VECTOR_STEPS,
        model.n_pads,
        model.touch_threshold_n,
        model.window_steps,
        np.random.default_rng(0),
    )
    targets = reference_joint_targets(policy_file, forces)
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "exported_by": f"proleg {__version__}",
        "n_pads": model.n_pads,
        "n_joints": model.n_joints,
        "n_inputs": model.n_inputs,
        "inputs": model.inputs,
        "use_bias": model.use_bias,
        "weights": model.weights.tolist(),
        "constants": {
            "touch_threshold_n": model.touch_threshold_n,
            "window_steps": model.window_steps,
            "adapter_gain": model.adapter_gain,
            "period_steps": model.period_steps,
            "angular_rate_rad_per_step": model.angular_rate_rad_per_step,
            "amplitude_rad": model.amplitude_rad.tolist(),
            "joint_phase_rad": model.joint_phase_rad.tolist(),
            "control_step_s": model.control_step_s,
        },
        "step": STEP,
        "test_vectors": {"pad_forces_n": forces.tolist(), "joint_targets_rad": targets.tolist()},
        "trained_with": model.trained_with,
        "source": model.source,
    }
