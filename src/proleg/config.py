"""The one typed configuration of proleg: Tables I and II, physics, scenario, learner.

A configuration is a tree of frozen dataclasses. It is built from layers of TOML, each
overriding the one before:

1. the defaults of the dataclasses (the paper's values where it gives them);
2. the scenario file (``--scenario NAME`` for a file shipped in ``proleg/scenarios``, or
   a path), itself a partial configuration;
3. the user's configuration file (``--config FILE``);
4. a learner preset (``proleg train --learner NAME``, ``LEARNER_PRESETS``);
5. single values from the command line (``--set section.key=value``).

Unknown keys, wrong types and out-of-range values are refused with a ``ConfigError`` that
names the key and the file it came from, before anything runs.
"""

from __future__ import annotations

import dataclasses
import difflib
import tomllib
import types
import typing
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Literal

import tomli_w

from proleg.control._checks import in_range
from proleg.control.controller import ControllerConfig
from proleg.control.imu import ImuConfig
from proleg.control.policy import PolicyConfig
from proleg.learners.learner import LearnerConfig
from proleg.learners.names import KINDS, POPULATION_KINDS, PRESETS, kind_choices, title
from proleg.world.physics import PhysicsConfig
from proleg.world.robot import RobotConfig
from proleg.world.task import MAX_STEPS as MAX_STEPS  # re-exported: the episode's section
from proleg.world.task import EpisodeConfig, RewardConfig
from proleg.world.terrain import TerrainConfig

DEFAULT_SCENARIO = "climb"

#: The most episodes of a training run (the paper: 1000; 1e5 of 4000 steps are days).
MAX_EPISODES = 100_000
#: Where a population learner's candidates may run (``TrainingConfig.population_backend``).
POPULATION_BACKENDS = ("lanes", "processes", "ray")
#: The most worker processes or Ray actors of one run.
MAX_WORKERS = 4096
#: The widest start spread of training over perturbed starts (``training.start_spread_m``):
#: 0.25 m keeps the start on the flat lead-in of every shipped scenario.
MAX_START_SPREAD_M = 0.25
#: Seeds are 64-bit integers, as TOML (config.toml) stores them: 0 <= seed < 2**63.
MAX_SEED = 2**63 - 1
#: The most seeds of one ``--seeds`` (one world each in a lockstep batch).
MAX_SEEDS = 1000


def one_line(text: str) -> str:
    r"""``text`` with its control characters escaped (``\n``, ``\r``, ``\x00``): one line.

    A name the user gave can hold a newline; an error message that quotes it stays one line.
    """
    return "".join(
        c if c.isprintable() or c == " " else c.encode("unicode_escape").decode("ascii")
        for c in str(text)
    )


class ConfigError(ValueError):
    """A configuration value that cannot be used; the message names the key and source.

    Its text is one line whatever the names it quotes (see ``one_line``).
    """

    def __str__(self) -> str:
        return one_line(super().__str__())


class TooManySeeds(ConfigError):
    """More seeds than ``MAX_SEEDS`` at once."""


@dataclass(frozen=True)
class TrainingConfig:
    """The episodic training loop.

    Attributes:
        episodes: number of episodes (the paper: 1000), 1 to ``MAX_EPISODES`` (100 000,
            days of training; more is a typo).
        seed: seed of the weight initialisation and the exploration noise, 0 to
            ``MAX_SEED`` (2**63 - 1: a TOML integer, as config.toml stores it).
        checkpoint_every: episodes between checkpoints, 1 to ``MAX_EPISODES``.
        episodes_per_update: episodes run under the same weights before one update
            (gradients averaged); the paper's update is 1. At most ``MAX_EPISODES``.
        initial_policy: a policy file (or a run folder, for its ``policy.json``) whose
            weights every seed starts from instead of the random initialisation (a warm
            start, e.g. from a ``climb`` policy onto ``paper``); its policy inputs and
            feedback targets must be this run's. "" (the default) starts at random.
        population_backend: where a population learner's (``pgpe``, ``ars``, ``cmaes``)
            candidates run: "lanes" (threads of this process, the default), "processes"
            (worker processes on this machine, past the GIL) or "ray" (Ray actors: this
            machine's Ray, or the cluster of ``RAY_ADDRESS``); the same bits on each
            (``proleg.learning.population_workers``, docs/performance.md).
        population_workers: the worker processes or actors of "processes" and "ray", 0
            to ``MAX_WORKERS`` (0: one per core of this machine).
        start_spread_m: training over perturbed starts (a deviation from the paper, which
            trains from one start): each update's episodes start shifted along x by a
            draw in ± this, in metres, one draw per seed and update, the same for the
            update's candidates (``proleg.learning.trainer.start_shifts_m``). 0 (the
            default) trains from the nominal start, bit for bit as before. At most
            ``MAX_START_SPREAD_M``; the start must stay on the flat lead-in.
    """

    episodes: int = 1000
    seed: int = 0
    checkpoint_every: int = 25
    episodes_per_update: int = 1
    initial_policy: str = ""
    population_backend: Literal["lanes", "processes", "ray"] = "lanes"
    population_workers: int = 0
    start_spread_m: float = 0.0

    def __post_init__(self) -> None:
        in_range("training.episodes", self.episodes, 1, MAX_EPISODES)
        in_range("training.seed", self.seed, 0, MAX_SEED)
        in_range("training.checkpoint_every", self.checkpoint_every, 1, MAX_EPISODES)
        in_range("training.episodes_per_update", self.episodes_per_update, 1, MAX_EPISODES)
        if self.population_backend not in POPULATION_BACKENDS:
            raise ValueError(
                f"training.population_backend must be one of "
                f"{', '.join(map(repr, POPULATION_BACKENDS))}, got {self.population_backend!r}"
            )
        in_range("training.population_workers", self.population_workers, 0, MAX_WORKERS)
        if not 0.0 <= self.start_spread_m <= MAX_START_SPREAD_M:  # False for NaN too
            raise ValueError(
                f"training.start_spread_m must be in 0..{MAX_START_SPREAD_M}, "
                f"got {self.start_spread_m}"
            )


def whole_updates(episodes: int, learner: LearnerConfig) -> int:
    """``episodes`` rounded up to whole updates of ``learner`` (a multiple of its population).

    A population learner (``pgpe``, ``ars``, ``cmaes``) runs ``learner.population`` episodes
    an update, every one of them counted; ``reinforce`` takes any number (its last update
    may be short), so its ``episodes`` come back as they are.
    """
    if not KINDS[learner.kind].population:
        return episodes
    population = learner.population
    return -(-episodes // population) * population


def rounding_note(given: str, episodes: int, learner: LearnerConfig) -> str:
    """The one line that says ``episodes`` were rounded up to whole updates.

    Args:
        given: how the number was given: ``--episodes 10``, ``--set training.episodes=10``,
            or a file's name (then the key and value are added).
        episodes: the number given.
        learner: the learner that rounds it (``whole_updates``).
    """
    if not given.startswith("--"):
        given = f"training.episodes = {episodes} ({given})"
    name = title(learner.kind)
    return (
        f"{given} rounded up to {whole_updates(episodes, learner)}: "
        f"{name} updates every {learner.population} episodes"
    )


@dataclass(frozen=True)
class ScenarioInfo:
    """Which scenario the configuration was built on.

    Attributes:
        name: the scenario's name (a file in ``proleg/scenarios`` or a user's file).
        description: one line on what it is for.
    """

    name: str = DEFAULT_SCENARIO
    description: str = ""


@dataclass(frozen=True)
class Config:
    """Everything a run needs; each section is a TOML table of the same name."""

    scenario: ScenarioInfo = field(default_factory=ScenarioInfo)
    robot: RobotConfig = field(default_factory=RobotConfig)
    terrain: TerrainConfig = field(default_factory=TerrainConfig)
    physics: PhysicsConfig = field(default_factory=PhysicsConfig)
    episode: EpisodeConfig = field(default_factory=EpisodeConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    policy: PolicyConfig = field(default_factory=PolicyConfig)
    learner: LearnerConfig = field(default_factory=LearnerConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    training: TrainingConfig = field(default_factory=TrainingConfig)
    imu: ImuConfig = field(default_factory=ImuConfig)

    def __post_init__(self) -> None:
        sensed = self.policy.sensor_inputs
        if sensed and not self.robot.imu:
            raise ValueError(
                f"policy.inputs lists {', '.join(map(repr, sensed))}, read from the inertial "
                "sensor, but robot.imu = false (set robot.imu = true)"
            )
        if self.policy.antithetic and self.training.episodes_per_update % 2:
            raise ValueError(
                "policy.antithetic needs an even training.episodes_per_update (each update "
                f"takes whole +/- pairs), got {self.training.episodes_per_update}"
            )
        kind = self.learner.kind
        if not KINDS[kind].population:
            if self.learner.std_learning_rate > 0 and self.policy.exploration != "parameter":
                raise ValueError(
                    "learner.std_learning_rate > 0 needs policy.exploration = 'parameter' "
                    "(it adapts the σ of the weight perturbations; set it to 0, or take "
                    "the paper's learner whole with --learner reinforce)"
                )
            defaults = LearnerConfig()
            for key in ("population", "fitness_shaping", "top_directions"):
                value = getattr(self.learner, key)
                # top_directions: ARS's default b, or 0, the default that run folders of
                # "reinforce" wrote before ARS was the default
                if value != getattr(defaults, key) and (key, value) != ("top_directions", 0):
                    raise ValueError(
                        f"learner.{key} = {value!r} is an option of the population learners "
                        f"(learner.kind = {kind_choices(POPULATION_KINDS)}), not of '{kind}'"
                    )
            return
        # the population learners draw their own perturbations, a population per update
        # (policy.exploration is reinforce's choice and is not read by them: they always
        # perturb the weights; either value loads, so run folders of both defaults do)
        for key, value, default in (
            ("policy.antithetic", self.policy.antithetic, False),
            ("training.episodes_per_update", self.training.episodes_per_update, 1),
        ):
            if value != default:
                raise ValueError(
                    f"{key} = {value!r} is an option of learner.kind = 'reinforce'; "
                    f"learner.kind = '{kind}' perturbs the weights itself, "
                    f"learner.population ({self.learner.population}) episodes per update "
                    f"(leave {key} at {default!r})"
                )
        if kind == "ars" and self.learner.std_learning_rate > 0:
            raise ValueError(
                "learner.std_learning_rate: ARS keeps its noise ν fixed by the reward "
                "(set 0; learner.std_decay schedules it)"
            )
        if kind != "ars" and self.learner.std_decay != 1.0:
            raise ValueError(
                f"learner.std_decay: only ARS has a ν schedule, not learner.kind = '{kind}'"
            )
        if self.training.episodes % self.learner.population:
            # (proleg train rounds a non-multiple up before it gets here: load_config's
            # ``round_episodes``; a run folder's config.toml always holds whole updates)
            up = whole_updates(self.training.episodes, self.learner)
            if up > MAX_EPISODES:
                up -= self.learner.population
            raise ValueError(
                f"training.episodes ({self.training.episodes}) must be a multiple of "
                f"learner.population ({self.learner.population}) for learner.kind = "
                f"'{kind}': every episode of an update counts, none is hidden (give a "
                f"multiple, e.g. {up}, or a learner of one episode an update: "
                "learner.kind = 'reinforce', --learner adaptive)"
            )

    def replace(self, **sections: Any) -> Config:
        """A copy with whole sections replaced."""
        return dataclasses.replace(self, **sections)


# -- building dataclasses from TOML tables, strictly -------------------------------------------
def _check_type(value: Any, hint: Any, key: str, source: str) -> Any:
    origin = typing.get_origin(hint)
    if origin is Literal:
        if value not in typing.get_args(hint):
            choices = ", ".join(repr(c) for c in typing.get_args(hint))
            raise ConfigError(f"{source}: {key} must be one of {choices}, got {value!r}")
        return value
    if origin in (types.UnionType, typing.Union):
        errors = []
        for option in typing.get_args(hint):
            try:
                return _check_type(value, option, key, source)
            except ConfigError as error:
                if typing.get_origin(option) is tuple and isinstance(value, list | tuple):
                    raise  # a list is told what the list option wants
                errors.append(error)
        raise errors[0]
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{source}: {key} must be true or false, got {value!r}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{source}: {key} must be an integer, got {value!r}")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{source}: {key} must be a number, got {value!r}")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(f"{source}: {key} must be a string, got {value!r}")
        return value
    if origin is tuple:
        if not isinstance(value, list | tuple):
            hint = ""
            if isinstance(value, str) and value.startswith("["):
                hint = " (its strings need quotes, e.g. ['offset', 'amplitude'])"
            elif isinstance(value, str):
                hint = f" (a list of one: [{value!r}])"
            raise ConfigError(f"{source}: {key} must be a list, got {value!r}{hint}")
        (item,) = typing.get_args(hint)[:1]
        return tuple(_check_type(v, item, f"{key}[{i}]", source) for i, v in enumerate(value))
    return value


def build(cls: type, table: dict[str, Any], where: str, sources: dict[str, str]) -> Any:
    """Build dataclass ``cls`` from a TOML table, refusing unknown keys and wrong types.

    Args:
        cls: the dataclass.
        table: its values; missing keys keep their defaults.
        where: the dotted name of the table (``""`` for the root).
        sources: for each dotted key, where its value came from (for messages).
    """
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    kwargs: dict[str, Any] = {}
    for key, value in table.items():
        dotted = f"{where}.{key}" if where else key
        source = sources.get(dotted, "config")
        if key not in names:
            elsewhere = _sections_with(key, where)
            hint = (
                f" (did you mean {' or '.join(elsewhere)}?)"
                if elsewhere
                else did_you_mean(key, names, "known keys")
            )
            raise ConfigError(f"{source}: unknown key '{dotted}'{hint}")
        if dataclasses.is_dataclass(hints[key]):
            if not isinstance(value, dict):
                raise ConfigError(f"{source}: '{dotted}' must be a table")
            kwargs[key] = build(hints[key], value, dotted, sources)
        else:
            kwargs[key] = _check_type(value, hints[key], dotted, source)
    try:
        return cls(**kwargs)
    except ValueError as error:
        message = str(error)
        mentioned = [k for k in sources if k in message]
        culprit = sources[max(mentioned, key=len)] if mentioned else "config"
        raise ConfigError(f"{culprit}: {message}") from None


def _sections_with(key: str, section: str) -> list[str]:
    """``other.key`` for every other section of ``Config`` that has a key ``key``.

    An unknown key of one section that exists in another (``terrain.friction``:
    ``robot.friction``) was most likely meant there.
    """
    if not section or "." in section:
        return []
    hints = typing.get_type_hints(Config)
    return [
        f"{name}.{key}"
        for name, hint in hints.items()
        if name != section
        and dataclasses.is_dataclass(hint)
        and key in {f.name for f in dataclasses.fields(hint)}
    ]


def _merge(
    base: dict[str, Any],
    layer: dict[str, Any],
    source: str,
    sources: dict[str, str],
    prefix: str = "",
) -> None:
    for key, value in layer.items():
        dotted = f"{prefix}.{key}" if prefix else key
        if isinstance(value, dict) and isinstance(base.get(key), dict):
            _merge(base[key], value, source, sources, dotted)
        else:
            base[key] = value
            if isinstance(value, dict):
                for inner in _flatten(value, dotted):
                    sources[inner] = source
            sources[dotted] = source


def _flatten(table: dict[str, Any], prefix: str) -> list[str]:
    keys = []
    for key, value in table.items():
        dotted = f"{prefix}.{key}"
        keys.append(dotted)
        if isinstance(value, dict):
            keys.extend(_flatten(value, dotted))
    return keys


def did_you_mean(key: str, known: typing.Sequence[str], listing: str = "known") -> str:
    """The hint after "unknown key": the closest known name, else all of them.

    Args:
        key: the unknown name.
        known: the names that exist.
        listing: how to introduce the list when no name is close (``"; known: a, b"``).
    """
    close = difflib.get_close_matches(key, list(known), n=1)
    if close:
        return f" (did you mean '{close[0]}'?)"
    return f"; {listing}: {', '.join(known)}"


def read_toml(path: Path, kind: str = "TOML file") -> dict[str, Any]:
    """The tables of a TOML file; every way of failing is a ``ConfigError`` naming it.

    Args:
        path: the file.
        kind: what the file is, for the messages ("TOML file", "sweep file", ...).
    """
    path = Path(path)
    try:
        return tomllib.loads(path.read_bytes().decode("utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such {'file' if kind == 'TOML file' else kind}") from None
    except IsADirectoryError:
        raise ConfigError(f"{path}: a folder, not a {kind}") from None
    except OSError as error:  # permission denied, a path through a file, ...
        raise ConfigError(f"{path}: cannot read it ({error.strerror or error})") from None
    except UnicodeDecodeError as error:
        raise ConfigError(
            f"{path}: not a {kind} (not UTF-8 text: byte {error.start} is "
            f"{error.object[error.start]:#04x})"
        ) from None
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"{path}: not valid TOML ({error})") from None
    except ValueError:  # "embedded null byte"
        raise ConfigError(f"{str(path)!r}: not a file name (it holds a NUL character)") from None


def scenario_names() -> list[str]:
    """The scenarios shipped with proleg."""
    folder = resources.files("proleg") / "scenarios"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def scenario_path(name_or_path: str) -> Path:
    """The TOML file of a shipped scenario name, or the user's scenario file."""
    candidate = Path(name_or_path)
    if name_or_path and (candidate.suffix == ".toml" or candidate.exists()):
        return candidate
    shipped = resources.files("proleg") / "scenarios" / f"{name_or_path}.toml"
    if not shipped.is_file():
        raise ConfigError(
            f"unknown scenario '{name_or_path}' (shipped: {', '.join(scenario_names())}; "
            "or give a path to a .toml file)"
        )
    return Path(str(shipped))


class Override(typing.NamedTuple):
    """A ``section.key=value`` override with the source its errors name.

    A command option that sets a key (``proleg train --episodes N``) passes one, so that
    an error names the option as the user gave it, not ``--set``.
    """

    text: str
    source: str


def parse_override(text: str) -> tuple[list[str], Any]:
    """Parse ``section.key=value``; the value is read as TOML, else taken as a string."""
    if "=" not in text:
        raise ConfigError(f"--set {text!r}: expected section.key=value")
    key, raw = text.split("=", 1)
    parts = key.strip().split(".")
    if len(parts) < 2 or not all(parts):
        raise ConfigError(f"--set {text!r}: expected section.key=value")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    return parts, value


def parse_seeds(value: str | int | typing.Sequence[int]) -> list[int]:
    """``"0-9"``, ``"0,3,5"``, ``"2"``, ``2`` or ``[0, 3, 5]`` → distinct seeds.

    The one seed-list parser (``--seeds`` and a sweep file's ``sweep.seeds``): at most
    ``MAX_SEEDS`` seeds, each in 0..``MAX_SEED``.

    Raises:
        TooManySeeds: more than ``MAX_SEEDS``.
        ConfigError: for anything else (the message quotes ``value``).
    """
    shape = ConfigError(f"seeds {value!r}: expected distinct integers >= 0, e.g. 0-9 or 0,3,5")
    if isinstance(value, bool):
        raise shape
    if isinstance(value, int):
        seeds = [value]
    elif isinstance(value, list | tuple):
        if not all(isinstance(v, int) and not isinstance(v, bool) for v in value):
            raise shape
        seeds = list(value)
    elif isinstance(value, str):
        seeds = []
        try:
            for part in value.split(","):
                if "-" in part.strip()[1:]:
                    low, high = part.split("-", 1)
                    if int(high) - int(low) >= MAX_SEEDS:
                        raise _too_many(value, int(high) - int(low) + 1)
                    seeds.extend(range(int(low), int(high) + 1))
                else:
                    seeds.append(int(part))
        except TooManySeeds:
            raise  # (a ValueError too: the reason, not the shape)
        except ValueError:
            raise ConfigError(f"seeds {value!r}: expected e.g. 0-9 or 0,3,5") from None
    else:
        raise shape
    if not seeds or min(seeds) < 0 or len(set(seeds)) != len(seeds):
        raise shape
    if len(seeds) > MAX_SEEDS:
        raise _too_many(value, len(seeds))
    if max(seeds) > MAX_SEED:
        raise ConfigError(f"seeds {value!r}: a seed must be <= 2**63 - 1, got {max(seeds)}")
    return seeds


def _too_many(value: Any, count: int) -> TooManySeeds:
    return TooManySeeds(f"seeds {value!r}: at most {MAX_SEEDS} seeds at once, got {count}")


#: ``proleg train --learner NAME``: each learner with the settings measured for it
#: (docs/learners.md). Every preset sets every key that any of them sets, so the preset
#: alone decides the learner whatever the layers below it hold; ``--set`` still overrides.
#: "ars" is the default learner (the dataclasses' defaults, since it crossed earliest and
#: most reliably of the learners compared on one budget, docs/learners.md); "adaptive" was
#: the default until ARS; "reinforce" is the paper's, exactly (eq. 9 with
#: σ = 0.1 on the outputs, α = 0.1, b = 0). The names and each one's ``learner.kind`` are
#: those of the registry, ``proleg.learners.names.PRESETS`` (``_complete_presets``).
LEARNER_PRESETS: dict[str, dict[str, dict[str, Any]]] = {
    "adaptive": {
        "learner": {
            "learning_rate": 1.0,
            "baseline": "moving_average",
            "std_learning_rate": 0.5,
            "std_min": 0.05,
        },
        "policy": {"exploration": "parameter", "exploration_std": 0.5},
    },
    "reinforce": {
        "learner": {
            "learning_rate": 0.1,
            "baseline": "zero",
            "std_learning_rate": 0.0,
            "std_min": 0.05,
        },
        "policy": {"exploration": "output", "exploration_std": 0.1},
    },
    "pgpe": {
        "learner": {
            "population": 8,
            "learning_rate": 0.1,
            "std_learning_rate": 0.1,
            "std_min": 0.05,
        },
        "policy": {"exploration_std": 0.5},
    },
    "ars": {
        "learner": {
            "population": 8,
            "top_directions": 2,
            "learning_rate": 0.05,
            "std_learning_rate": 0.0,
        },
        "policy": {"exploration_std": 0.3},
    },
    "cmaes": {
        "learner": {"population": 10, "std_learning_rate": 0.0},
        "policy": {"exploration_std": 0.5},
    },
}


def _complete_presets() -> None:
    """Give every preset its registry's kind, and the keys it leaves out at their defaults."""
    if set(LEARNER_PRESETS) != set(PRESETS):
        raise RuntimeError("LEARNER_PRESETS and proleg.learners.names.PRESETS name two sets")
    for name, preset in LEARNER_PRESETS.items():
        preset["learner"] = {"kind": PRESETS[name].kind, **preset["learner"]}
    defaults = {"learner": to_dict(LearnerConfig()), "policy": to_dict(PolicyConfig())}
    keys = {
        (section, key)
        for preset in LEARNER_PRESETS.values()
        for section in preset
        for key in preset[section]
    }
    for preset in LEARNER_PRESETS.values():
        for section, key in sorted(keys):
            preset.setdefault(section, {}).setdefault(key, defaults[section][key])


def load_config(
    scenario: str | None = None,
    config_file: str | Path | None = None,
    overrides: typing.Sequence[str | Override] = (),
    learner: str | None = None,
    round_episodes: typing.Callable[[str], None] | None = None,
) -> Config:
    """Resolve the layers into one checked ``Config`` (see the module docstring).

    Args:
        scenario: a shipped scenario name or a scenario file; None takes the one the
            config file names, or ``climb``.
        config_file: the user's TOML file, or None.
        overrides: ``section.key=value`` strings (source ``--set TEXT``) or ``Override``s.
        learner: a name of ``LEARNER_PRESETS``, or None.
        round_episodes: given, a ``training.episodes`` that is not a multiple of a
            population learner's ``learner.population`` (from whichever layer) is rounded
            up to whole updates (``whole_updates``) and this is told in one line
            (``rounding_note``), as ``proleg train`` does; None refuses it.

    Raises:
        ConfigError: naming the key and its source.
    """
    user: dict[str, Any] = read_toml(Path(config_file)) if config_file else {}
    if scenario is None:
        scenario = user.get("scenario", {}).get("name", DEFAULT_SCENARIO)
    path = scenario_path(str(scenario))
    data: dict[str, Any] = {}
    sources: dict[str, str] = {}
    _merge(data, read_toml(path), str(path), sources)
    data.setdefault("scenario", {}).setdefault("name", path.stem)
    if config_file:
        _merge(data, user, str(config_file), sources)
    if learner is not None:
        if learner not in LEARNER_PRESETS:
            raise ConfigError(
                f"--learner {learner!r}: unknown learner"
                + did_you_mean(learner, list(LEARNER_PRESETS), "learners")
            )
        preset = {section: dict(keys) for section, keys in LEARNER_PRESETS[learner].items()}
        _merge(data, preset, f"--learner {learner}", sources)
    _apply_overrides(data, overrides, sources)
    note = _round_episodes(data, sources) if round_episodes is not None else None
    config = build(Config, data, "", sources)
    if note is not None:  # told only of a configuration that builds: a refusal is one line
        assert round_episodes is not None
        round_episodes(note)
    return config


def _round_episodes(data: dict[str, Any], sources: dict[str, str]) -> str | None:
    """Round ``training.episodes`` of the merged tables up to whole updates (in place).

    Anything that is not a number of episodes in range, or a learner section that does not
    build, is left as it is: ``build`` refuses it with its own message.

    Returns:
        The note that says so (``rounding_note``), or None where nothing was rounded.
    """
    training = data.get("training", {})
    learner_table = data.get("learner", {})
    if not isinstance(training, dict) or not isinstance(learner_table, dict):
        return None
    episodes = training.get("episodes", TrainingConfig.episodes)
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        return None
    try:
        learner = build(LearnerConfig, learner_table, "learner", sources)
    except ConfigError:
        return None
    rounded = whole_updates(episodes, learner)
    if rounded == episodes or rounded > MAX_EPISODES:
        return None
    data.setdefault("training", {})["episodes"] = rounded
    return rounding_note(sources.get("training.episodes", "the default"), episodes, learner)


def _apply_overrides(
    data: dict[str, Any], overrides: typing.Sequence[str | Override], sources: dict[str, str]
) -> None:
    """Merge ``section.key=value`` overrides into ``data`` (in place), each its own source.

    A plain string's source is ``--set TEXT``; an ``Override`` names its own.
    """
    for override in overrides:
        text, source = (
            (override.text, override.source)
            if isinstance(override, Override)
            else (override, f"--set {override}")
        )
        parts, value = parse_override(text)
        nested: dict[str, Any] = {parts[-1]: value}
        for part in reversed(parts[:-1]):
            nested = {part: nested}
        _merge(data, nested, source, sources)


def to_dict(config: Any) -> dict[str, Any]:
    """The configuration as plain TOML-able tables."""
    return dataclasses.asdict(config)


def dumps(config: Config) -> str:
    """The configuration as TOML, every value written out."""
    return tomli_w.dumps(to_dict(config))


_complete_presets()


def from_dict(data: dict[str, Any], source: str = "config") -> Config:
    """Build a ``Config`` from tables (e.g. a run folder's ``config.toml``)."""
    sources: dict[str, str] = {}
    _merge({}, data, source, sources)
    return build(Config, data, "", sources)


#: Keys added after run folders were written without them, whose default is not the value
#: those runs had: a resolved configuration (``dumps`` writes every key) that lacks one was
#: written before the key existed, in a world where it had this value. The servos were given
#: an armature (default 3e-3 kg·m², docs/physics.md, "Servo inertia"); runs trained before
#: it had none.
KEYS_ADDED_LATER: dict[tuple[str, str], Any] = {
    ("robot", "joint_armature_kgm2"): 0.0,
    # the population learners (ARS among them, the default since): a folder written before
    # learner.kind existed trained eq. 9 (their other keys are unused by it)
    ("learner", "kind"): "reinforce",
}


def read_config(path: str | Path, overrides: typing.Sequence[str] = ()) -> Config:
    """Read a resolved configuration written by ``dumps`` (a run folder's config.toml).

    Keys of ``KEYS_ADDED_LATER`` that the file lacks take the value they had when it was
    written, so an old run resumes and evaluates in its own world. ``overrides``
    (``section.key=value``) apply on top.
    """
    data = read_toml(Path(path))
    for (section, key), value in KEYS_ADDED_LATER.items():
        table = data.get(section)
        if isinstance(table, dict) and key not in table:
            table[key] = value
    sources: dict[str, str] = {}
    _merge({}, data, str(path), sources)
    _apply_overrides(data, overrides, sources)
    return build(Config, data, "", sources)
