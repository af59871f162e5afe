"""The controller as C99: one header and one source, weights as ``static const`` arrays.

On AVR (``__AVR__``) the arrays are ``PROGMEM`` (they stay in flash, read with ``memcpy_P``);
elsewhere the same text compiles to plain ``const`` arrays, read as they are.

No dynamic allocation, no global state: the caller owns a ``proleg_state``, calls
``proleg_init`` once and ``proleg_step`` once per control step. ``proleg_real`` is
``double`` or ``float``, chosen at export time; in float every constant is a float
literal and the maths is ``sinf`` / ``tanhf``, so that a single-precision FPU (a
Cortex-M4F) never falls back to software double. The step is the one of
``proleg.export.model`` (eqs. 1-5 and 7, deterministic), in the same order of operations
as ``proleg.control``.
"""

from __future__ import annotations

import textwrap
from typing import Literal

import numpy as np

from proleg import __version__
from proleg.export.model import ExportModel, ExportRefused

Precision = Literal["double", "float"]
PRECISIONS = ("double", "float")
#: The largest magnitude a C ``float`` holds (IEEE single precision).
FLOAT_MAX = float(np.finfo(np.float32).max)
HEADER_NAME = "proleg_controller.h"
SOURCE_NAME = "proleg_controller.c"

#: Per ``policy.inputs``: the network input x_i from ``touching`` (s_i) and
#: ``periodic_touch`` (S_i), as 0/1 integers.
_INPUT_EXPRESSION = {
    "module_state": "periodic_touch",
    "contact": "touching",
    "loss_of_touch": "!periodic_touch",
}


def literal(value: float, precision: Precision) -> str:
    """A C literal that reads back as exactly ``value`` rounded to ``precision``.

    Double: Python's shortest round-trip repr; float: numpy's shortest float32 digits with
    an ``f`` suffix (so that the compiler rounds the decimal once, to the same float).
    """
    value = float(value)
    if not np.isfinite(value):
        raise ValueError(f"cannot export the non-finite constant {value}")
    if precision == "double":
        text = repr(value)
        assert float(text) == value
        return text
    with np.errstate(over="ignore"):
        single = np.float32(value)
    if not np.isfinite(single):
        raise ValueError(f"the constant {value:g} is beyond float's range (±{FLOAT_MAX:g})")
    if single == 0 or 1e-4 <= abs(single) < 1e6:
        text = np.format_float_positional(single, unique=True, trim="0")
    else:
        text = np.format_float_scientific(single, unique=True, trim="-")
    assert np.float32(text) == single
    return text + "f"


def _array(values: np.ndarray, precision: Precision) -> str:
    return ", ".join(literal(v, precision) for v in np.asarray(values).reshape(-1))


def _matrix(weights: np.ndarray, precision: Precision) -> str:
    rows = [f"    {{{_array(row, precision)}}}" for row in weights]
    return "{\n" + ",\n".join(rows) + "\n}"


def _provenance(model: ExportModel, precision: Precision) -> str:
    source = model.source
    lines = [f"Exported by proleg {__version__} (--target c --precision {precision}); do not edit."]
    if "policy_file" in source:
        lines.append(f"Policy file: {source['policy_file']}")
        lines.append(f"Its SHA-256: {source['policy_sha256']}")
    options = [
        f"{section}.{key}={value!r}"
        for section, values in model.trained_with.items()
        for key, value in values.items()
    ]
    lines += textwrap.wrap("Trained with: " + ", ".join(options), 88, subsequent_indent="  ")
    return "\n".join(f" * {line}".rstrip() for line in lines)


def header(model: ExportModel, precision: Precision) -> str:
    """The text of ``proleg_controller.h``."""
    real = "double" if precision == "double" else "float"
    rate = (
        f"\n/** The control step the policy was trained at, in seconds: call proleg_step at this"
        f" rate. */\n#define PROLEG_CONTROL_STEP_S {literal(model.control_step_s, 'double')}\n"
        if model.control_step_s is not None
        else ""
    )
    return f"""/* {HEADER_NAME}: a trained proleg controller (sinusoidal generators, sensor filter,
 * behaviour adapter and the network without its Gaussian units), in C99.
 *
{_provenance(model, precision)}
 *
 * Use:
 *     proleg_state state;
 *     proleg_init(&state);
 *     every control step: proleg_step(&state, pad_forces_n, joint_targets_rad);
 *
 * Pad forces are the raw touch-pad forces in newtons, head first (pad 1 is the head's);
 * joint targets are the servo angles in radians, head first (joint 1 is between the head
 * segment and the one behind it). No allocation, no global state: one proleg_state per
 * robot. Link with the maths library (-lm).
 */
#ifndef PROLEG_CONTROLLER_H
#define PROLEG_CONTROLLER_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {{
#endif

/** The arithmetic of this export ({real}: chosen at export time). */
typedef {real} proleg_real;

/** Touch pads I (the network's module-state inputs). */
#define PROLEG_N_PADS {model.n_pads}
/** Joints J (servo targets). */
#define PROLEG_N_JOINTS {model.n_joints}
{rate}
/** The controller's state between control steps. */
typedef struct {{
    /** p = t mod T: the generator's phase step (eq. 1). */
    uint32_t phase_step;
    /** c_i: control steps since pad i last touched, saturated at kT + 1 (eq. 3). */
    uint32_t steps_since_touch[PROLEG_N_PADS];
    /** Omega_j: the behaviour adapter's offsets in radians (eq. 4). */
    proleg_real offset_rad[PROLEG_N_JOINTS];
}} proleg_state;

/** Start (or restart) at control step 0: Omega = 0, every pad in "periodic touch". */
void proleg_init(proleg_state *state);

/** One control step: raw pad forces (N) in, joint targets (rad) out; advances the state. */
void proleg_step(proleg_state *state, const proleg_real pad_forces_n[PROLEG_N_PADS],
                 proleg_real joint_targets_rad[PROLEG_N_JOINTS]);

#ifdef __cplusplus
}}
#endif

#endif /* PROLEG_CONTROLLER_H */
"""


def source(model: ExportModel, precision: Precision) -> str:
    """The text of ``proleg_controller.c``."""
    if model.inputs not in _INPUT_EXPRESSION:
        raise ValueError(f"policy.inputs = {model.inputs!r} has no C expression")
    if not 0 < model.window_steps < 2**31 or not 0 < model.period_steps < 2**31:
        raise ValueError("the filter window and the period must be below 2**31 control steps")
    f = "f" if precision == "float" else ""
    one, zero = literal(1.0, precision), literal(0.0, precision)
    bias = (
        f"    x[PROLEG_N_PADS] = {one}; /* the bias unit (policy.use_bias) */\n"
        if model.use_bias
        else ""
    )
    rate = literal(model.angular_rate_rad_per_step, precision)
    unused = "        (void)periodic_touch;\n" if model.inputs == "contact" else ""
    return f"""/* {SOURCE_NAME}: the step of {HEADER_NAME} (eqs. 1-5 and 7 of the paper).
 *
{_provenance(model, precision)}
 */
#include "{HEADER_NAME}"

#include <math.h>

#ifdef __AVR__
/* On AVR (avr-gcc) a const array would be copied to RAM at start: the arrays stay in flash
 * (PROGMEM) and are read with memcpy_P. Elsewhere they are plain const arrays. */
#include <avr/pgmspace.h>
#include <string.h>
#define PROLEG_ROM PROGMEM
static proleg_real proleg_rom_read(const proleg_real *address)
{{
    proleg_real value;
    memcpy_P(&value, address, sizeof value);
    return value;
}}
#define PROLEG_READ(constant) proleg_rom_read(&(constant))
#else
#define PROLEG_ROM
#define PROLEG_READ(constant) (constant)
#endif

/* The network's input units I' (the pads, plus the bias unit when policy.use_bias). */
#define PROLEG_N_INPUTS {model.n_inputs}
/* T: control steps per gait period. */
#define PROLEG_PERIOD_STEPS {model.period_steps}u
/* kT: the sensor filter's window (eq. 3), in control steps. */
#define PROLEG_WINDOW_STEPS {model.window_steps}u

/* Theta of eq. 2, newtons. */
static const proleg_real proleg_touch_threshold_n = {literal(model.touch_threshold_n, precision)};
/* g = 1 - exp(-1/tau) of eq. 4 (exact for lambda held over a control step). */
static const proleg_real proleg_adapter_gain = {literal(model.adapter_gain, precision)};
/* 2 pi / T of eq. 1, radians per control step. */
static const proleg_real proleg_angular_rate_rad_per_step = {rate};
/* A_j of eq. 1, radians. */
static const proleg_real proleg_amplitude_rad[PROLEG_N_JOINTS] PROLEG_ROM = {{
    {_array(model.amplitude_rad, precision)}}};
/* psi_j = (j theta) mod 2 pi of eq. 1, radians. */
static const proleg_real proleg_joint_phase_rad[PROLEG_N_JOINTS] PROLEG_ROM = {{
    {_array(model.joint_phase_rad, precision)}}};
/* w_ij of eq. 5: row i is input unit i (pad i, then the bias unit), column j is joint j. */
static const proleg_real proleg_weights[PROLEG_N_INPUTS][PROLEG_N_JOINTS] PROLEG_ROM = \
{_matrix(model.weights, precision)};

void proleg_init(proleg_state *state)
{{
    state->phase_step = 0u;
    for (int i = 0; i < PROLEG_N_PADS; ++i) {{
        state->steps_since_touch[i] = 0u;
    }}
    for (int j = 0; j < PROLEG_N_JOINTS; ++j) {{
        state->offset_rad[j] = {zero};
    }}
}}

void proleg_step(proleg_state *state, const proleg_real pad_forces_n[PROLEG_N_PADS],
                 proleg_real joint_targets_rad[PROLEG_N_JOINTS])
{{
    proleg_real x[PROLEG_N_INPUTS];
    for (int i = 0; i < PROLEG_N_PADS; ++i) {{
        /* eq. 2: s_i */
        const int touching = pad_forces_n[i] > proleg_touch_threshold_n;
        /* eq. 3: S_i = 1 while pad i touched within the last kT + 1 steps */
        if (touching) {{
            state->steps_since_touch[i] = 0u;
        }} else if (state->steps_since_touch[i] <= PROLEG_WINDOW_STEPS) {{
            state->steps_since_touch[i] += 1u;
        }}
        const int periodic_touch = state->steps_since_touch[i] <= PROLEG_WINDOW_STEPS;
{unused}        /* the network's input x_i (policy.inputs = {model.inputs}) */
        x[i] = ({_INPUT_EXPRESSION[model.inputs]}) ? {one} : {zero};
    }}
{bias}    const proleg_real angle_rad = (proleg_real)state->phase_step * \
proleg_angular_rate_rad_per_step;
    for (int j = 0; j < PROLEG_N_JOINTS; ++j) {{
        /* eq. 5: y_j = tanh(sum_i x_i w_ij); eq. 7 without the Gaussian unit: lambda = y */
        proleg_real net = {zero};
        for (int i = 0; i < PROLEG_N_INPUTS; ++i) {{
            net += x[i] * PROLEG_READ(proleg_weights[i][j]);
        }}
        proleg_real lambda = tanh{f}(net);
        if (lambda > {one}) {{
            lambda = {one};
        }} else if (lambda < -{one}) {{
            lambda = -{one};
        }}
        /* eq. 4: Omega_j += g (A_j lambda_j - Omega_j) */
        const proleg_real amplitude_rad = PROLEG_READ(proleg_amplitude_rad[j]);
        const proleg_real target_rad = amplitude_rad * lambda;
        state->offset_rad[j] += proleg_adapter_gain * (target_rad - state->offset_rad[j]);
        /* eq. 1: phi_j = A_j sin(2 pi p / T + psi_j) + Omega_j */
        joint_targets_rad[j] = amplitude_rad *
            sin{f}(angle_rad + PROLEG_READ(proleg_joint_phase_rad[j])) + state->offset_rad[j];
    }}
    /* p = (t + 1) mod T: the phase is reduced, so the sine's argument stays below 4 pi */
    state->phase_step = state->phase_step + 1u == PROLEG_PERIOD_STEPS ? 0u : \
state->phase_step + 1u;
}}
"""


def check_float_range(weights: np.ndarray) -> None:
    """Refuse weights that a C ``float`` cannot hold (they would round to infinity).

    Raises:
        ExportRefused: naming the first such weight, its value and float's range.
    """
    with np.errstate(over="ignore"):
        beyond = ~np.isfinite(np.asarray(weights, dtype=np.float64).astype(np.float32))
    if beyond.any():
        i, j = np.argwhere(beyond)[0]
        raise ExportRefused(
            f"weights[{i}][{j}] = {weights[i, j]:g} is beyond float's range "
            f"(±{FLOAT_MAX:g}); export with --precision double"
        )


def c_files(model: ExportModel, precision: Precision) -> dict[str, str]:
    """File name → text of the C export."""
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {PRECISIONS}, got {precision!r}")
    if precision == "float":
        check_float_range(model.weights)
    return {HEADER_NAME: header(model, precision), SOURCE_NAME: source(model, precision)}
