"""Eq. 10: the episode's reward, a weighted mean of normalised speed and touch ratio.

    reward = η · v / v0 + (1 - η) · Σ_i Σ_t S_(i,t) / (m n)

v is the forward (+x) speed of the robot's centre of mass over the episode, v0 the speed of
the same gait (open loop) on flat ground, S the module states of eq. 3, m the number of
modules and n the number of control steps.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

RESULT_KEYS = (
    "reward",
    "speed_ratio",
    "touch_ratio",
    "distance_m",
    "speed_m_per_s",
    "crossed",
    "steps_to_cross",
)


def eq10_reward(eta: float, speed_ratio: float, touch_ratio: float) -> float:
    """Eq. 10 from its two ratios."""
    return eta * speed_ratio + (1.0 - eta) * touch_ratio


@dataclass(frozen=True)
class EpisodeResult:
    """What one episode achieved.

    Attributes:
        reward: eq. 10, exactly ``eta * speed_ratio + (1 - eta) * touch_ratio``.
        speed_ratio: v / v0.
        touch_ratio: the mean of S over all modules and steps.
        distance_m: forward (+x) displacement of the centre of mass.
        speed_m_per_s: v, ``distance_m`` over the episode's duration.
        crossed: whether the tail passed the success line.
        steps_to_cross: the control step count at which it did, or None.
        eta: η of eq. 10 (not part of ``as_dict``).
        steps_to_fall: the control step count at which the robot left the track (fell
            off its side or below the ground), or None (not part of ``as_dict``). A fallen
            world is frozen: its distance is the one it had then, and its module states
            count as 0 ("loss of touch") for the rest of the episode.
    """

    reward: float
    speed_ratio: float
    touch_ratio: float
    distance_m: float
    speed_m_per_s: float
    crossed: bool
    steps_to_cross: int | None
    eta: float = 0.8
    steps_to_fall: int | None = None

    @property
    def fell(self) -> bool:
        """Whether the robot left the track."""
        return self.steps_to_fall is not None

    @property
    def speed_term(self) -> float:
        """η · v / v0, the first term of eq. 10."""
        return self.eta * self.speed_ratio

    @property
    def touch_term(self) -> float:
        """(1 - η) · mean(S), the second term of eq. 10."""
        return (1.0 - self.eta) * self.touch_ratio

    def as_dict(self) -> dict[str, Any]:
        """The result's public fields, ``RESULT_KEYS`` in order."""
        values = asdict(self)
        return {key: values[key] for key in RESULT_KEYS}
