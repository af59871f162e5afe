"""The real-time loop of ``proleg drive``: a policy's controller on a robot, step by step.

The deterministic controller of a policy file (the network's mean: the Gaussian units
removed, as in the paper's evaluation) runs one control step per period on a ``Robot``::

    every period: Q → F (pad forces R_t)  → controller (eqs. 1-8)  → T → A (targets φ_t)

``drive`` keeps the timing (how late each step started, the deadlines missed), writes every
step to a CSV log as it goes (``DriveLog``), and ends with the safe posture (every joint at
0 rad) after its last step, at Ctrl-C or SIGTERM, and at the first fault of the line.
``proleg drive`` (``proleg.shell.drive_command``) parses its options and prints around it.
"""

from __future__ import annotations

import csv
import statistics
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

import numpy as np

from proleg.control import Controller, GaussianPolicy, NeuralFeedback
from proleg.formats.policy_file import PolicyFile
from proleg.robot.interface import Robot, RobotFault

#: How often the safe posture is sent before giving up (a lost port: once).
SAFE_POSTURE_ATTEMPTS = 3


# -- the controller ------------------------------------------------------------------------------
def deterministic_controller(policy_file: PolicyFile) -> Controller:
    """Fig. 1 with the policy's weights and controller settings, without the Gaussian units.

    One robot (B = 1), I = the policy's touch pads, J = its outputs: what ``make_feedback``
    builds for ``proleg run --controller POLICY``, without the simulator.
    """
    weights = np.asarray(policy_file.weights, dtype=np.float64)[None]
    policy = GaussianPolicy(weights, policy_file.policy, None, deterministic=True)
    return Controller(
        policy_file.controller,
        policy_file.n_outputs,
        policy_file.n_modules,
        NeuralFeedback(policy),
        1,
    )


# -- the log -------------------------------------------------------------------------------------
class DriveLog:
    """The CSV log of a drive: one row per control step, then the fault and the safe posture.

    Columns: ``step`` (t), ``time_s`` (when the step started, from the drive's start),
    ``late_ms`` (start minus deadline), ``exchange_ms`` (the step's Q/F, controller and
    T/A), ``missed`` (1: the step ended after its period), ``robot_time_ms`` (the robot's
    clock in its A frame), ``force_n_1..I`` (R_t), ``target_rad_1..J`` (φ_t as sent),
    ``event`` (empty for a step; ``fault: ...`` and ``safe posture: ...`` rows at the end).
    A step whose T frame failed still has its row, with the targets computed and ``targets
    sent, not acknowledged`` (or ``targets not sent``, beyond ±90°) as its event, and no
    ``robot_time_ms``. The safe posture's row has zero targets only when it was
    acknowledged. Every row is flushed as it is written: a drive that dies keeps its log.
    """

    def __init__(self, path: Path, n_pads: int, n_joints: int) -> None:
        self.path = path
        self._file: TextIO = open(path, "w", newline="")  # noqa: SIM115  (closed in close)
        self._writer = csv.writer(self._file)
        self._n_pads, self._n_joints = n_pads, n_joints
        self._writer.writerow(
            ["step", "time_s", "late_ms", "exchange_ms", "missed", "robot_time_ms"]
            + [f"force_n_{i + 1}" for i in range(n_pads)]
            + [f"target_rad_{j + 1}" for j in range(n_joints)]
            + ["event"]
        )
        self._file.flush()

    def step(
        self,
        step: int,
        time_s: float,
        late_s: float,
        exchange_s: float,
        missed: bool,
        robot_time_ms: int | None,
        force_n: np.ndarray,
        target_rad: np.ndarray,
        event: str = "",
    ) -> None:
        """One control step's row (``event``: what became of its T frame, if it failed)."""
        self._writer.writerow(
            [step, f"{time_s:.6f}", f"{1000 * late_s:.3f}", f"{1000 * exchange_s:.3f}"]
            + [int(missed), "" if robot_time_ms is None else robot_time_ms]
            + [repr(float(f)) for f in force_n.reshape(-1)]
            + [repr(float(a)) for a in target_rad.reshape(-1)]
            + [event]
        )
        self._file.flush()

    def event(self, step: int, time_s: float, text: str, targets_zero: bool = False) -> None:
        """A row that is no control step: a fault, or the safe posture (its zero targets)."""
        targets = ["0.0"] * self._n_joints if targets_zero else [""] * self._n_joints
        self._writer.writerow(
            [step, f"{time_s:.6f}", "", "", "", ""] + [""] * self._n_pads + targets + [text]
        )
        self._file.flush()

    def close(self) -> None:
        """Close the file."""
        self._file.close()


# -- timing --------------------------------------------------------------------------------------
@dataclass
class Timing:
    """How late the steps started and how long they took, in seconds.

    Attributes:
        period_s: the control period.
        late_s: start minus deadline of each step.
        exchange_s: each step's duration (both exchanges and the controller).
        missed: steps that ended after their period (the next deadline).
    """

    period_s: float
    late_s: list[float] = field(default_factory=list)
    exchange_s: list[float] = field(default_factory=list)
    missed: int = 0

    @property
    def steps(self) -> int:
        """Steps done."""
        return len(self.late_s)

    @property
    def jitter_s(self) -> float:
        """The standard deviation of the steps' lateness (0 below two steps)."""
        return statistics.pstdev(self.late_s) if len(self.late_s) > 1 else 0.0

    def status(self) -> str:
        """One line: steps, lateness, jitter, missed deadlines."""
        if not self.late_s:
            return "waiting for the first step"
        return (
            f"late mean {1000 * statistics.fmean(self.late_s):.2f} ms, max "
            f"{1000 * max(self.late_s):.2f} ms  jitter {1000 * self.jitter_s:.2f} ms  "
            f"exchange max {1000 * max(self.exchange_s):.2f} ms  missed {self.missed}"
        )


@dataclass
class DriveOutcome:
    """How a drive ended.

    Attributes:
        steps: control steps done.
        timing: their timing.
        fault: the fault that stopped it, or None.
        interrupt: the Ctrl-C or signal that stopped it, or None.
        faults: every fault met, per kind (the safe posture's too).
        safe_posture: what became of the safe posture ("acknowledged", "not acknowledged
            (...)").
    """

    steps: int
    timing: Timing
    fault: RobotFault | None = None
    interrupt: KeyboardInterrupt | None = None
    faults: dict[str, int] = field(default_factory=dict)
    safe_posture: str = ""


def drive(
    robot: Robot,
    controller: Controller,
    period_s: float,
    steps: int | None,
    log: DriveLog,
    on_step: Callable[[Timing], None] | None = None,
) -> DriveOutcome:
    """The real-time loop: one control step per period, then the safe posture.

    Step t is due at ``t * period_s`` after the start (on ``robot.clock``); a step that
    starts a whole period late moves the grid (no burst of catch-up steps). Any fault,
    Ctrl-C or SIGTERM stops the loop; the safe posture is sent in every case (up to
    ``SAFE_POSTURE_ATTEMPTS`` times while it is not acknowledged, not at all once the port
    is lost), also before any other exception (a full disk under the log) is raised on.

    Args:
        robot: the robot (its ``hello`` done).
        controller: Fig. 1 for B = 1 with the robot's pads and joints.
        period_s: the control period.
        steps: steps to run (None: until Ctrl-C or a fault).
        log: where every step goes.
        on_step: called with the ``Timing`` after each step (the display).

    Returns:
        How it ended; a ``KeyboardInterrupt`` is caught and returned, not raised.
    """
    clock = robot.clock
    timing = Timing(period_s)
    outcome = DriveOutcome(0, timing)
    origin = clock.now_s()
    t = 0
    try:
        while steps is None or t < steps:
            deadline = origin + t * period_s
            clock.sleep_until(deadline)
            start = clock.now_s()
            if start > deadline + period_s:  # a whole period late: the grid moves
                origin, deadline = start - t * period_s, start
            force = robot.read_forces_n()
            target = controller.step(force)
            try:
                robot.write_targets_rad(target)
            except RobotFault as fault:  # the step's row all the same, then the fault's
                end = clock.now_s()
                sent = "not sent" if fault.kind == "out_of_range" else "sent, not acknowledged"
                log.step(
                    t,
                    start - origin,
                    start - deadline,
                    end - start,
                    end > deadline + period_s,
                    None,
                    force,
                    target,
                    f"targets {sent}",
                )
                raise
            end = clock.now_s()
            missed = end > deadline + period_s
            timing.late_s.append(start - deadline)
            timing.exchange_s.append(end - start)
            timing.missed += missed
            log.step(
                t,
                start - origin,
                start - deadline,
                end - start,
                missed,
                getattr(robot, "robot_time_ms", None),
                force,
                target,
            )
            t += 1
            outcome.steps = t
            if on_step is not None:
                on_step(timing)
    except RobotFault as fault:
        outcome.fault = fault
        outcome.faults[fault.kind] = outcome.faults.get(fault.kind, 0) + 1
        log.event(t, clock.now_s() - origin, f"fault: {fault.kind}: {fault}")
    except KeyboardInterrupt as interrupt:
        outcome.interrupt = interrupt
        log.event(t, clock.now_s() - origin, "interrupted")
    except Exception:  # the log's disk, a bug: the robot is still straightened, then it raises
        _safe_posture(robot, outcome)
        raise
    outcome.safe_posture = _safe_posture(robot, outcome)
    acknowledged = outcome.safe_posture == "acknowledged"  # zero targets only when they hold
    log.event(t, clock.now_s() - origin, f"safe posture: {outcome.safe_posture}", acknowledged)
    return outcome


def send_safe_posture(
    robot: Robot,
    fault: RobotFault | None,
    on_fault: Callable[[RobotFault], None] | None = None,
) -> str:
    """Send the safe posture (up to ``SAFE_POSTURE_ATTEMPTS`` times); what became of it.

    Args:
        robot: the robot.
        fault: the fault that ended the exchanges, if any (a lost port is not written to).
        on_fault: called with each fault an attempt meets (the drive loop counts them).

    Returns:
        "acknowledged", or in words why not.
    """
    if fault is not None and fault.kind == "port_lost":
        return "not sent (the port is gone)"
    last = ""
    for _ in range(SAFE_POSTURE_ATTEMPTS):
        try:
            robot.command_safe_posture()
            return "acknowledged"
        except RobotFault as error:
            if on_fault is not None:
                on_fault(error)
            last = f"{error.kind}: {error}"
            if error.kind == "port_lost":
                break
        except KeyboardInterrupt:
            return "interrupted (a second Ctrl-C)"
    return f"not acknowledged ({last})"


def _safe_posture(robot: Robot, outcome: DriveOutcome) -> str:
    """Send the safe posture until acknowledged, counting its faults in ``outcome``."""

    def count(fault: RobotFault) -> None:
        outcome.faults[fault.kind] = outcome.faults.get(fault.kind, 0) + 1

    return send_safe_posture(robot, outcome.fault, count)
