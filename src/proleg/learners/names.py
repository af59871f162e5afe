"""The one registry of the learners' names: every ``learner.kind``, and every preset.

A **kind** (``learner.kind`` in a configuration) is an algorithm: eq. 9's episodic
REINFORCE, or a population learner. A **preset** (``proleg train --learner NAME``,
``proleg config --learner NAME``) is a kind with the settings measured for it
(``proleg.config.LEARNER_PRESETS`` holds those settings). Most presets carry their kind's
name; ``adaptive`` is REINFORCE (eq. 9) with parameter exploration and an adapted σ, and
``reinforce`` the paper's learner exactly. ``proleg config --list-learners`` prints the
presets with their kinds.

Every other place that names a learner (the checks of ``LearnerConfig``, the population
learners' factory, the notes of ``proleg.config``, the CLI's ``--learner`` choices) reads
it here.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass


@dataclass(frozen=True)
class KindSpec:
    """One algorithm, the value of ``learner.kind``.

    Attributes:
        title: how messages name it ("ARS").
        population: True for a population learner (a population of deterministic
            episodes per update); False for eq. 9's REINFORCE (one stochastic episode per
            seed, the per-step eligibility).
        summary: one line on what it is.
    """

    title: str
    population: bool
    summary: str


#: The kinds, in the order messages list them.
KINDS: dict[str, KindSpec] = {
    "reinforce": KindSpec(
        "reinforce", False, "episodic REINFORCE, the paper's eq. 9 (one episode per update)"
    ),
    "pgpe": KindSpec("PGPE", True, "symmetric PGPE (Sehnke et al. 2010)"),
    "ars": KindSpec("ARS", True, "augmented random search V1-t (Mania et al. 2018)"),
    "cmaes": KindSpec("CMA-ES", True, "CMA-ES (Hansen) through the cma package"),
}

#: The kinds of the population learners (``proleg.learners.population``).
POPULATION_KINDS = tuple(kind for kind, spec in KINDS.items() if spec.population)


@dataclass(frozen=True)
class Preset:
    """One ``--learner NAME``: a kind with its measured settings.

    Attributes:
        kind: its ``learner.kind``.
        summary: one line on it.
    """

    kind: str
    summary: str


#: The presets, in the order ``--learner`` offers them (ARS first: the default).
PRESETS: dict[str, Preset] = {
    "ars": Preset("ars", "the default: ARS, 8 episodes an update"),
    "adaptive": Preset("reinforce", "eq. 9 with parameter exploration and an adapted σ"),
    "reinforce": Preset("reinforce", "the paper's learner exactly: eq. 9, σ = 0.1, α = 0.1, b = 0"),
    "pgpe": Preset("pgpe", "symmetric PGPE, 8 episodes an update, σ adapted"),
    "cmaes": Preset("cmaes", "CMA-ES, 10 episodes an update (needs the cma package)"),
}


def kind_choices(kinds: Iterable[str] = KINDS) -> str:
    """Kinds as a message lists them: 'reinforce', 'pgpe', 'ars' or 'cmaes'."""
    quoted = [f"'{kind}'" for kind in kinds]
    return ", ".join(quoted[:-1]) + " or " + quoted[-1]


def title(kind: str) -> str:
    """How messages name the learner of ``kind`` (the kind itself if it is not one)."""
    return KINDS[kind].title if kind in KINDS else kind


def preset_listing() -> str:
    """The presets, one a line: name, kind, summary (``proleg config --list-learners``)."""
    width = max(map(len, PRESETS))
    return "\n".join(
        f"{name:<{width}}  learner.kind = {preset.kind!r:<11}  {preset.summary}"
        for name, preset in PRESETS.items()
    )
