"""Sources of the sensory input λ of the behaviour adapter (Fig. 1's high level).

Each maps what the sensor filter computed this step (s and S, shape (B, I)) to a
``FeedbackOutput``: the network input x it read, y and λ of shape (B, J):

- ``OpenLoop``: λ = 0, the plain linear gait (Ω stays 0);
- ``TouchReflex``: a hand-made reflex on the raw contacts s, the reference of NOTES.md;
- ``NeuralFeedback``: the paper's learned network (eqs. 5-7) on the module states S.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol

import numpy as np

from proleg.control.policy import GaussianPolicy


class FeedbackOutput(NamedTuple):
    """What a high level gives for one control step (unpacks as (x, y, λ)).

    Attributes:
        network_input: x, what it read, (B, I'): S, s, 1 - S (and the bias unit).
        mean: y, its deterministic output, (B, J).
        sensory_input: λ, what goes to the behaviour adapter (eq. 4), (B, J).
    """

    network_input: np.ndarray
    mean: np.ndarray
    sensory_input: np.ndarray


class SensoryFeedback(Protocol):
    """What the controller asks of a high level."""

    n_outputs: int

    def reset(self) -> None:
        """Start a new episode."""
        ...

    def respond(self, contact: np.ndarray, module_state: np.ndarray) -> FeedbackOutput:
        """(x, y, λ) for one control step's s and S."""
        ...


class OpenLoop:
    """No feedback: λ = y = 0, so Ω stays 0 and eq. 1 is the plain sine gait."""

    def __init__(self, n_outputs: int) -> None:
        self.n_outputs = int(n_outputs)

    def reset(self) -> None:
        """Nothing to reset: it has no state."""

    def respond(self, contact: np.ndarray, module_state: np.ndarray) -> FeedbackOutput:
        """λ = 0 for every joint."""
        zeros = np.zeros((module_state.shape[0], self.n_outputs))
        return FeedbackOutput(module_state, zeros, zeros.copy())


class TouchReflex:
    """A reflex on raw touch that bridges dips (from ``../shared/NOTES.md``).

    λ_i = 1 when both pads next to joint i (pads i and i+1) are unloaded while some pad
    ahead (1..i-1) and some pad behind (i+2..I) are loaded; otherwise λ_i = 0. A positive
    offset bends the body concave up, so it pushes the unloaded middle down into the dip.
    """

    def __init__(self, n_outputs: int) -> None:
        self.n_outputs = int(n_outputs)

    def reset(self) -> None:
        """Nothing to reset: it has no state."""

    def respond(self, contact: np.ndarray, module_state: np.ndarray) -> FeedbackOutput:
        """λ from the raw contacts s of this step."""
        touching = contact > 0
        n = self.n_outputs
        ahead = np.cumsum(touching, axis=1)[:, : n - 1] > 0  # any of pads 1..i-1, i = 2..n
        ahead = np.concatenate([np.zeros((touching.shape[0], 1), dtype=bool), ahead], axis=1)
        behind_counts = np.cumsum(touching[:, ::-1], axis=1)[:, ::-1]  # pads k..I
        behind = np.zeros_like(ahead)
        behind[:, : n - 1] = behind_counts[:, 2 : n + 1] > 0  # any of pads i+2..I
        free = ~touching[:, :n] & ~touching[:, 1 : n + 1]
        lam = (free & ahead & behind).astype(np.float64)
        return FeedbackOutput(contact, lam, lam.copy())


class NeuralFeedback:
    """The paper's learned policy on the filtered module states S (eqs. 5-7)."""

    def __init__(self, policy: GaussianPolicy) -> None:
        self.policy = policy
        self.n_outputs = policy.n_outputs

    def reset(self) -> None:
        """Start an episode (the held exploration noise is drawn anew)."""
        self.policy.reset()

    def respond(self, contact: np.ndarray, module_state: np.ndarray) -> FeedbackOutput:
        """(x, y, λ) of the network for S (or s, or 1 - S: ``policy.inputs``)."""
        kind = self.policy.config.inputs
        if kind == "contact":
            return FeedbackOutput(*self.policy.act(contact))
        if kind == "loss_of_touch":
            return FeedbackOutput(*self.policy.act(1.0 - module_state))
        return FeedbackOutput(*self.policy.act(module_state))
