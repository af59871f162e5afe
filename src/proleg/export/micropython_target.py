"""The controller as one MicroPython module that imports only ``math``.

The module holds the weights and constants as tuples and a ``Controller`` with ``reset``
and ``step(pad_forces_n, joint_targets_rad=None)``; the step allocates nothing when the
caller passes its own list for the targets. It runs unchanged under CPython (the tests
compare it there with ``proleg.control``) and under MicroPython.

Precision: the module computes in whatever ``float`` the interpreter has. CPython and
MicroPython's unix port use double (equal to ``proleg.control`` within 1e-12 rad); most
microcontroller ports (rp2, stm32, esp32 by default) are built single precision
(``MICROPY_FLOAT_IMPL_FLOAT``), where the joint targets carry float32's rounding, ~1e-6 rad:
the generator's phase is reduced to one period, so that error does not grow with time.
Ports whose floats are boxed in 30 bits (``MICROPY_OBJ_REPR_C``) lose two more bits.
"""

from __future__ import annotations

from proleg import __version__
from proleg.export.model import ExportModel

MODULE_NAME = "proleg_controller.py"

_INPUT_EXPRESSION = {
    "module_state": "1.0 if periodic_touch else 0.0",
    "contact": "1.0 if touching else 0.0",
    "loss_of_touch": "0.0 if periodic_touch else 1.0",
}


def _floats(values) -> str:
    return ", ".join(repr(float(v)) for v in values)


def micropython_module(model: ExportModel) -> str:
    """The text of ``proleg_controller.py``."""
    if model.inputs not in _INPUT_EXPRESSION:
        raise ValueError(f"policy.inputs = {model.inputs!r} has no MicroPython expression")
    rows = "\n".join(f"    ({_floats(row)},)," for row in model.weights)
    source = model.source
    provenance = f"Exported by proleg {__version__} (--target micropython); do not edit."
    if "policy_file" in source:
        provenance += (
            f"\nPolicy file: {source['policy_file']}\nIts SHA-256: {source['policy_sha256']}"
        )
    rate = (
        f"\n#: The control step the policy was trained at, in seconds: call step at this rate.\n"
        f"CONTROL_STEP_S = {model.control_step_s!r}\n"
        if model.control_step_s is not None
        else ""
    )
    bias = "        x[N_PADS] = 1.0  # the bias unit (policy.use_bias)\n" if model.use_bias else ""
    return f'''"""A trained proleg controller: generators, sensor filter, adapter and network.

{provenance}

Uses only ``math``. Computes in the interpreter's float: double on CPython and the unix
port (equal to proleg.control within 1e-12 rad); single precision on most microcontroller
ports (about 1e-6 rad; the generator's phase is reduced to one period, so the error does
not grow with time).

Use::

    import proleg_controller
    controller = proleg_controller.Controller()
    targets = [0.0] * proleg_controller.N_JOINTS
    every control step: controller.step(pad_forces_n, targets)

Pad forces are the raw touch-pad forces in newtons, head first; joint targets are servo
angles in radians, head first. A NaN force reads as "no touch".
"""

import math

#: Touch pads I (the network's module-state inputs).
N_PADS = {model.n_pads}
#: Joints J.
N_JOINTS = {model.n_joints}
#: The network's input units (the pads, plus the bias unit when policy.use_bias).
N_INPUTS = {model.n_inputs}
{rate}#: T: control steps per gait period.
PERIOD_STEPS = {model.period_steps}
#: kT: the sensor filter's window (eq. 3), in control steps.
WINDOW_STEPS = {model.window_steps}
#: Theta of eq. 2, newtons.
TOUCH_THRESHOLD_N = {model.touch_threshold_n!r}
#: g = 1 - exp(-1/tau) of eq. 4.
ADAPTER_GAIN = {model.adapter_gain!r}
#: 2 pi / T of eq. 1, radians per control step.
ANGULAR_RATE_RAD_PER_STEP = {model.angular_rate_rad_per_step!r}
#: A_j of eq. 1, radians.
AMPLITUDE_RAD = ({_floats(model.amplitude_rad)},)
#: psi_j = (j theta) mod 2 pi of eq. 1, radians.
JOINT_PHASE_RAD = ({_floats(model.joint_phase_rad)},)
#: w_ij of eq. 5: row i is input unit i (pad i, then the bias unit), column j joint j.
WEIGHTS = (
{rows}
)

try:
    _tanh = math.tanh
except AttributeError:  # a port built without the hyperbolic functions

    def _tanh(net):
        e = math.exp(-2.0 * abs(net))
        y = (1.0 - e) / (1.0 + e)
        return y if net >= 0.0 else -y


class Controller:
    """One robot's controller; ``step`` once per control step."""

    def __init__(self):
        self._x = [0.0] * N_INPUTS
        self._since = [0] * N_PADS
        self._offset = [0.0] * N_JOINTS
        self._phase = 0
        self.reset()

    def reset(self):
        """Back to control step 0: Omega = 0, every pad in "periodic touch"."""
        self._phase = 0
        for i in range(N_PADS):
            self._since[i] = 0
        for j in range(N_JOINTS):
            self._offset[j] = 0.0

    def step(self, pad_forces_n, joint_targets_rad=None):
        """One control step: raw pad forces (N) in, joint targets (rad) out.

        Args:
            pad_forces_n: N_PADS numbers, head first.
            joint_targets_rad: a list of N_JOINTS to write into (None: a new list).

        Returns:
            The joint targets (``joint_targets_rad`` when given).
        """
        x = self._x
        since = self._since
        for i in range(N_PADS):
            touching = pad_forces_n[i] > TOUCH_THRESHOLD_N  # eq. 2
            if touching:  # eq. 3: S_i = 1 while pad i touched in the last kT + 1 steps
                since[i] = 0
            elif since[i] <= WINDOW_STEPS:
                since[i] += 1
            periodic_touch = since[i] <= WINDOW_STEPS
            x[i] = {_INPUT_EXPRESSION[model.inputs]}  # policy.inputs = {model.inputs}
{bias}        if joint_targets_rad is None:
            joint_targets_rad = [0.0] * N_JOINTS
        angle = self._phase * ANGULAR_RATE_RAD_PER_STEP
        offset = self._offset
        for j in range(N_JOINTS):
            net = 0.0  # eq. 5: y_j = tanh(sum_i x_i w_ij); eq. 7 without noise: lambda = y
            for i in range(N_INPUTS):
                net += x[i] * WEIGHTS[i][j]
            lam = min(1.0, max(-1.0, _tanh(net)))
            amplitude = AMPLITUDE_RAD[j]
            offset[j] += ADAPTER_GAIN * (amplitude * lam - offset[j])  # eq. 4
            joint_targets_rad[j] = (  # eq. 1
                amplitude * math.sin(angle + JOINT_PHASE_RAD[j]) + offset[j]
            )
        self._phase = 0 if self._phase + 1 == PERIOD_STEPS else self._phase + 1
        return joint_targets_rad
'''
