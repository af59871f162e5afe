"""The Gymnasium environment ``proleg/CaterpillarClimb-v0``: the sensory-feedback loop as an MDP.

The agent replaces the high level of the paper's Fig. 1: each environment step it gives the
sensory input λ of every joint; the environment runs the rest of the controller and the
world exactly as ``proleg.world.episode.EpisodeRunner`` does: the same ``Simulation``,
``proleg.control.Controller``, ``proleg.world.task.Task`` (eq. 10, crossing, leaving the
track, the observation) and ``StepKernel``, whose controller step is split into its two
halves ``Controller.sense`` and ``Controller.act`` around the agent:

    λ_t → eq. 4 (Ω_t) → eq. 1 (φ_t) → one control step of physics → pads → eqs. 2-3 (S_t+1)

**One step = one control step** (``physics.control_step_s``, 0.05 s by default).

**Observation** (``Box``, float64, bounds below), in this order (``OBSERVATION_LAYOUT``;
``env.observation_slices`` gives each part's slice):

- ``module_state``: S of eq. 3, I values in {0, 1} (I = number of segments = pads);
- ``contact``: s of eq. 2, I values in {0, 1} (the raw touch of this control step);
- ``offset``: Ω / A of eq. 4, J values in [-1, 1] (J = I - 1 joints; the adapter's state,
  which the action only steers, so without it the observation would not be Markov);
- ``phase``: (sin, cos) of 2π t / T, where t is the control step at which the next action
  is applied and T the gait period (the clock of eq. 1);
- ``pitch``, only with ``robot.imu = true`` (``IMU_OBSERVATION``, appended last): each
  module's pitch from its accelerometer and gyro, noisy and filtered as for a policy
  (``proleg.control.imu``), θ / θ_max clipped to [-1, 1], I values. Without the IMU the
  observation is the four parts above, unchanged.

After ``reset`` the observation holds S_0, the module states computed from the pad forces of
the initial pose; after step t it holds S_(t+1), from the forces at the end of that step.

**Action**: λ in [-1, 1]^J (``Box``, float32, as deep-RL libraries expect; actions of any
float dtype are accepted and cast to the controller's float64). Zeros are the open-loop
gait. Values outside are clipped by the adapter, as the paper requires. The action drives the
offset alone (``controller.feedback = ["offset"]``, eq. 4): another list of feedback targets
(``proleg.control.controller``) is refused with a one-line ``ValueError`` for now (the
observation would also need the other targets' adapter states to stay Markov). The
``phase`` part of the observation is the nominal clock 2π t / T of eq. 1 (T =
``controller.period_steps``), also for the ODE generators, whose phase it equals while
nothing perturbs them; the sensor filter's window kT uses the same nominal T.

**Reward**: the per-step share of eq. 10, so that the sum over an episode of n =
``episode.steps`` steps is exactly the ``EpisodeRunner`` reward (up to rounding):

    r_t = η Δx_t / (n dt v0) + (1 - η) mean_i S_(i,t) / n,

where Δx_t is the forward displacement of the centre of mass during step t, dt the control
step, v0 the open-loop speed on flat ground (``proleg.world.episode.flat_speed``) and S_t the module
states the observation before step t showed (S_0 for the first step, as the runner averages
S_0..S_(n-1)). ``info`` carries both terms (``reward_speed``, ``reward_touch``) and
``distance_m`` (centre of mass, since reset), ``tail_x_m``, ``crossed`` (the tail passed the
success line, as in the runner) and ``steps_to_cross`` (-1 until it does).

**Episode end**: ``terminated`` is True once the robot has left the track (beside the
terrain's width or 0.2 m below the ground, ``proleg.world.task.off_track``): the runner
freezes such a world and adds nothing more to eq. 10, and so does this environment.
Otherwise episodes have a fixed length as in the paper (crossing is reported in ``info``,
not as termination). **Truncation** is the environment's own: ``truncated`` is True at
step n = ``episode.steps`` (the keyword ``episode_steps``, or the scenario's: 4000), the
length whose per-step rewards sum to eq. 10, whether the environment comes from
``gymnasium.make`` (the id registers no time limit of its own, so that n is the only one)
or from ``make_env`` (which also sets ``max_episode_steps = n`` on the spec).
Stepping past n is allowed and keeps adding the same per-step terms.

**Seeding**: the world and the controller are deterministic; ``reset(seed=...)`` seeds
``self.np_random`` (used by nothing here) and, with the IMU, picks its noise stream
(``imu_generators([seed])``, 0 until a seed is given), drawn anew from its start at every
reset; so every reset gives the same trajectory for the same actions (and the same seed).

**Registration**: gymnasium 1.x no longer loads the ``gymnasium.envs`` entry points that
gym 0.26 did (its plugin system, ``load_env_plugins``, was removed in 1.0), so a package
entry point would register nothing. Importing this module (``import proleg.envs``)
registers the environment (``register_envs``, idempotent); the package root does not, so
that ``import proleg.control`` loads no gymnasium. Either of these works::

    import proleg.envs  # noqa: F401
    env = gymnasium.make("proleg/CaterpillarClimb-v0", scenario="climb", episode_steps=400)

    env = gymnasium.make("proleg.envs:proleg/CaterpillarClimb-v0", terrain_height_m=0.2)

The keywords (``scenario``, ``config``, ``episode_steps``, ``terrain_height_m``,
``friction``, ``eta``, ``flat_speed_m_per_s``, and ``overrides`` for anything else) are
those of ``CaterpillarClimbEnv``.

A ``SimulationDiverged`` error of the simulation propagates out of ``step``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import gymnasium
import mujoco
import numpy as np
from gymnasium import spaces

from proleg.config import (
    DEFAULT_SCENARIO,
    Config,
    from_dict,
    load_config,
    parse_override,
    to_dict,
)
from proleg.control import Controller, OpenLoop
from proleg.control.imu import ImuFilter, imu_generators
from proleg.envs.flat_speed_cache import cached_flat_speed
from proleg.world.rendering import make_renderer
from proleg.world.simulation import Simulation
from proleg.world.task import IMU_OBSERVATION, OBSERVATION, StepKernel, Task

#: The Gymnasium id of the climbing task; ``import proleg.envs`` registers it.
ENV_ID = "proleg/CaterpillarClimb-v0"
CAMERA = "track"

#: The parts of the observation vector, in order: (name, what it is) (``Task.observation``).
OBSERVATION_LAYOUT = OBSERVATION


def env_config(
    scenario: str = DEFAULT_SCENARIO,
    config: Config | None = None,
    episode_steps: int | None = None,
    terrain_height_m: float | None = None,
    friction: float | None = None,
    eta: float | None = None,
    overrides: Sequence[str] = (),
) -> Config:
    """The configuration an environment runs on: a scenario (or ``config``) and the keywords.

    Args:
        scenario: a shipped scenario name (``climb``, ``flat``, ``paper``) or a TOML path;
            ignored when ``config`` is given.
        config: a resolved ``proleg.config.Config`` to use as it is (then only the
            keywords below change it).
        episode_steps: n of eq. 10 (``episode.steps``).
        terrain_height_m: the hills' height (``terrain.height_m``).
        friction: the pads' and segments' friction coefficient (``robot.friction``).
        eta: η of eq. 10 (``reward.eta``).
        overrides: any other value, as ``section.key=value`` strings (``--set``).

    Raises:
        proleg.config.ConfigError: a value out of range (the message names the key).
    """
    typed = {
        "episode.steps": episode_steps,
        "terrain.height_m": terrain_height_m,
        "robot.friction": friction,
        "reward.eta": eta,
    }
    sets = [f"{key}={value!r}" for key, value in typed.items() if value is not None]
    sets += list(overrides)
    if config is None:
        return load_config(scenario, None, sets)
    if not sets:
        return config
    return from_dict(_with_overrides(to_dict(config), sets), "the environment's config")


def _with_overrides(tables: dict[str, Any], sets: Sequence[str]) -> dict[str, Any]:
    for text in sets:
        parts, value = parse_override(text)
        table = tables
        for part in parts[:-1]:
            table = table.setdefault(part, {})
        table[parts[-1]] = value
    return tables


class CaterpillarClimbEnv(gymnasium.Env[np.ndarray, np.ndarray]):
    """The caterpillar on a scenario's terrain, the agent giving λ (see the module docstring).

    Args:
        scenario: a shipped scenario name (``climb``, ``flat``, ``paper``) or a TOML path.
        config: a resolved configuration instead of ``scenario`` (``env_config``).
        episode_steps: n of eq. 10, ``episode.steps`` (default: the scenario's).
        terrain_height_m: the hills' height, ``terrain.height_m``.
        friction: the friction coefficient, ``robot.friction``.
        eta: η of eq. 10, ``reward.eta``.
        overrides: any other value as ``section.key=value`` strings, as ``--set`` on the
            command line (e.g. ``["physics.timestep_s=0.001"]``).
        flat_speed_m_per_s: v0 of eq. 10, if the caller knows it (vector-env workers can
            share one); default: measured once per configuration and cached on disk
            (``proleg.envs.flat_speed_cache``).
        render_mode: None or ``"rgb_array"``.
        width: width of rendered frames in pixels (at most the model's offscreen buffer).
        height: height of rendered frames in pixels.

    Attributes:
        config: the resolved configuration.
        simulation: the world (a batch of one).
        task: eq. 10, the success line and the track (``proleg.world.task.Task``).
        episode_steps: n of eq. 10, ``config.episode.steps``.
        flat_speed_m_per_s: v0 of eq. 10.
        success_x_m: the tail must pass this x for ``crossed``.
        observation_slices: each part of ``OBSERVATION_LAYOUT`` → its slice.
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(
        self,
        scenario: str = DEFAULT_SCENARIO,
        overrides: Sequence[str] = (),
        render_mode: str | None = None,
        width: int = 640,
        height: int = 480,
        *,
        config: Config | None = None,
        episode_steps: int | None = None,
        terrain_height_m: float | None = None,
        friction: float | None = None,
        eta: float | None = None,
        flat_speed_m_per_s: float | None = None,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        self.config: Config = env_config(
            scenario, config, episode_steps, terrain_height_m, friction, eta, overrides
        )
        config = self.config
        if not config.controller.is_paper_feedback:
            raise ValueError(
                f"controller.feedback = {list(config.controller.feedback)}: {ENV_ID} takes "
                "λ for the offset only (['offset']); its action space does not grow yet"
            )
        self.render_mode = render_mode
        self.width = int(width)
        self.height = int(height)

        self.simulation = Simulation(
            config.robot,
            config.terrain,
            config.physics,
            config.episode.head_x_m,
            batch_size=1,
            nthread=1,
        )
        n_modules = config.robot.n_segments
        n_joints = n_modules - 1
        control = config.controller
        # Fig. 1 without its high level: the agent's action is λ.
        imu = (
            ImuFilter(config.imu, n_modules, config.physics.control_step_s, imu_generators([0]))
            if config.robot.imu
            else None
        )
        self._controller = Controller(
            control, n_joints, n_modules, OpenLoop(n_joints), batch_size=1, imu=imu
        )
        self._imu_seed = 0
        #: the parts of this environment's observation: ``OBSERVATION_LAYOUT``, and the
        #: pitch with the IMU (``IMU_OBSERVATION``)
        self.observation_layout = OBSERVATION_LAYOUT + (IMU_OBSERVATION if imu else ())
        self.episode_steps = config.episode.steps
        self.flat_speed_m_per_s = (
            cached_flat_speed(config.robot, config.physics, control, config.reward.flat_steps)
            if flat_speed_m_per_s is None
            else float(flat_speed_m_per_s)
        )
        self.task = Task.for_config(config, self.flat_speed_m_per_s)
        self.success_x_m = self.task.success_x_m
        self._kernel = StepKernel(self.simulation, self._controller, self.task)

        self._make_spaces(n_modules, n_joints)
        self.metadata = {**self.metadata, "render_fps": 1.0 / self.simulation.control_step_s}

        self._renderer: mujoco.Renderer | None = None
        self._contact = np.zeros((1, n_modules))
        self._module_state = np.ones((1, n_modules))
        self._reset_world()

    def _make_spaces(self, n_modules: int, n_joints: int) -> None:
        """The observation space (``OBSERVATION_LAYOUT``) and the action space (λ, float32)."""
        sizes = {
            "module_state": n_modules,
            "contact": n_modules,
            "offset": n_joints,
            "phase": 2,
            "pitch": n_modules,
        }
        self.observation_slices: dict[str, slice] = {}
        start = 0
        for name, _ in self.observation_layout:
            self.observation_slices[name] = slice(start, start + sizes[name])
            start += sizes[name]
        low = np.full(start, -1.0)
        low[: 2 * n_modules] = 0.0
        self.observation_space = spaces.Box(low, np.ones(start), dtype=np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, (n_joints,), dtype=np.float32)

    # -- the MDP -----------------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Back to the initial pose and the controller's initial state; observe S_0.

        Args:
            seed: seeds ``self.np_random`` only; the world is deterministic.
            options: ``{"start_shift_m": x}`` starts the robot shifted along x by x metres
                on the flat lead-in (a perturbed world's start, as ``proleg evaluate``'s);
                None or {} is the nominal start.

        Raises:
            ValueError: an option other than ``start_shift_m``, or a shift that is not a
                finite number.

        Returns:
            The observation (S_0 first) and the info of the module docstring (zeros).
        """
        super().reset(seed=seed)
        if seed is not None:
            self._imu_seed = int(seed)
        self._reset_world(_start_shift(options))
        return self._observation(), self._info(0.0, 0.0)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """One control step under the sensory input λ = ``action``.

        Args:
            action: λ, shape (J,), in [-1, 1] (clipped).

        Returns:
            (observation, reward, terminated, truncated, info). ``truncated`` is True at
            step n (``episode_steps``); ``terminated`` is True only when the robot left the
            track (``proleg.world.task.off_track``: beside the
            terrain or fallen below the ground), after which ``EpisodeRunner`` would add
            nothing more to eq. 10 either.
        """
        lam = np.asarray(action, dtype=np.float64).reshape(1, -1)
        terms = self._kernel.act(lam, self._module_state)
        self._contact, self._module_state = self._kernel.sense()
        self._pitch = self._kernel.sense_imu()
        fell = not bool(self.task.active[0])  # left the track, now or before
        ended = self.task.steps == self.episode_steps  # n of eq. 10: the episode's length
        info = self._info(float(terms.speed[0]), float(terms.touch[0]))
        return self._observation(), float(terms.reward[0]), fell, ended, info

    # -- rendering ---------------------------------------------------------------------------
    def render(self) -> np.ndarray | None:
        """A frame of the ``track`` camera, (height, width, 3) uint8; None without render_mode."""
        if self.render_mode is None:
            gymnasium.logger.warn("render() called without a render_mode; nothing to render")
            return None
        if self._renderer is None:
            self._renderer = make_renderer(self.simulation.model, self.width, self.height)
        self._renderer.update_scene(self.simulation.get_data(0), camera=CAMERA)
        return self._renderer.render()

    def close(self) -> None:
        """Free the renderer (safe to call twice)."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # -- internals ---------------------------------------------------------------------------
    def _reset_world(self, start_shift_m: float = 0.0) -> None:
        imu = self._controller.imu
        if imu is not None:
            imu.reseed(imu_generators([self._imu_seed]))
        self._kernel.reset(np.array([start_shift_m]) if start_shift_m else None)
        self._contact, self._module_state = self._kernel.sense()
        self._pitch = self._kernel.sense_imu()

    def _observation(self) -> np.ndarray:
        return self.task.observation(
            self._controller, self._contact, self._module_state, self._pitch
        )[0]

    def _info(self, reward_speed: float, reward_touch: float) -> dict[str, Any]:
        task = self.task
        return {
            "reward_speed": reward_speed,
            "reward_touch": reward_touch,
            "distance_m": float(self.simulation.com_view[0, 0] - task.start_x_m[0]),
            "crossed": bool(task.crossed_at[0] > 0),
            "steps_to_cross": int(task.crossed_at[0]),
            "tail_x_m": float(self.simulation.tail_x_view[0]),
        }


def register_envs() -> None:
    """Register ``proleg/CaterpillarClimb-v0`` with gymnasium, once (importing does it)."""
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(
            id=ENV_ID, entry_point="proleg.envs.caterpillar_climb:CaterpillarClimbEnv"
        )


def _start_shift(options: dict[str, Any] | None) -> float:
    """``reset``'s ``options``: the start shift along x (m), 0.0 without one."""
    options = dict(options or {})
    unknown = sorted(set(options) - {"start_shift_m"})
    if unknown:
        raise ValueError(f"reset options: only 'start_shift_m' is known, got {unknown}")
    shift = options.get("start_shift_m", 0.0)
    if isinstance(shift, bool) or not isinstance(shift, int | float) or not math.isfinite(shift):
        raise ValueError(f"reset option start_shift_m must be a finite number, got {shift!r}")
    return float(shift)


def make_env(
    scenario: str = DEFAULT_SCENARIO, overrides: Sequence[str] = (), **kwargs: Any
) -> gymnasium.Env:
    """``gymnasium.make`` of ``proleg/CaterpillarClimb-v0`` truncating at ``episode.steps``.

    Args:
        scenario: as ``CaterpillarClimbEnv``.
        overrides: as ``CaterpillarClimbEnv``.
        **kwargs: the environment's keywords (``config``, ``episode_steps``,
            ``render_mode``, ...) and ``gymnasium.make``'s.

    Returns:
        The wrapped environment, its ``TimeLimit`` at the configuration's n of eq. 10.
    """
    register_envs()
    keys = ("config", "episode_steps", "terrain_height_m", "friction", "eta")
    typed = {key: kwargs.get(key) for key in keys}
    steps = env_config(scenario, overrides=overrides, **typed).episode.steps
    kwargs.setdefault("max_episode_steps", steps)
    return gymnasium.make(ENV_ID, scenario=scenario, overrides=tuple(overrides), **kwargs)


register_envs()
