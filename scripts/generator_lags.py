"""The lag between neighbouring joints that each ODE generator keeps, run alone for many periods.

Run:  python scripts/generator_lags.py [--generators matsuoka,hopf] [--lags 100,45,37,120]
                                        [--period 20] [--periods 400] [--skip 50]

For each generator (``make_generator`` at Table II's A = 20°, T = ``--period`` steps,
which may be fractional) and each commanded lag θ, the generator alone (no simulation)
for ``--periods`` periods:

- ``free``: undriven;
- ``fast`` / ``slow``: under frequency feedback (``modulate(frequency_scale)``, the
  ``phase`` target) with the same factor on every joint, f = T/(T - 4) and T/(T + 5)
  (1.25 and 0.8 at T = 20): identical oscillators, so the lag should stay θ;
- ``shift``: every joint at f = 1 except that, for the first 5 periods (rounded to whole
  steps, n), joint i runs at f_i = 1 + 0.02 (i - 1): the lag between joints i and i+1
  should then move by 0.02 · 360° · n/T (36° at T = 20) and stay there, for oscillators
  that are not coupled (Matsuoka's); the coupled chains pull it back to θ.

The lag is read from the outputs alone: a sine of the run's period (T/f) fitted by least
squares to each joint's output over every window of ``--window`` periods (whole steps),
joint i+1's phase minus joint i's, wrapped to (-180°, 180°]. Exact for a sine; for another
waveform at a period of a whole number of steps the samples meet the cycle at the same
phases every period and the harmonics T/f ± 1, aliased onto the first, bias the fitted
phase (up to 0.7° for Matsuoka's at T = 20, 1.2° at T/f = 16); at ``--period 20.618``
(20 plus the golden ratio's fractional part; T/f = 16.618 and 25.618) the samples spread
over the cycle and the bias averages out (to 0.1° over windows of 20 periods). Printed:
the least and the largest lag over the windows after the first ``--skip`` periods, over
all neighbour pairs, and the expected lag.
"""

from __future__ import annotations

import argparse

import numpy as np

from proleg.control import make_generator
from proleg.shell.interrupts import run_script

J = 6
SHIFT_PERIODS = 5
SHIFT_RATE = 0.02  # f_i - 1 = SHIFT_RATE (i - 1) during the shift
CASES = ("free", "fast", "slow", "shift")


def fitted_lags_deg(outputs: np.ndarray, period_steps: float, window: int) -> np.ndarray:
    """Lags between neighbours of fitted sines per window of steps, (windows, J - 1), degrees."""
    lags = []
    for start in range(0, outputs.shape[0] - window + 1, window):
        t = np.arange(start, start + window) * 2 * np.pi / period_steps
        design = np.stack([np.sin(t), np.cos(t), np.ones_like(t)], axis=1)
        (sine, cosine, _), *_ = np.linalg.lstsq(design, outputs[start : start + window], None)
        phase = np.arctan2(cosine, sine)  # R sin(ωt + φ) = R cos φ sin ωt + R sin φ cos ωt
        lags.append(np.rad2deg((np.diff(phase) + np.pi) % (2 * np.pi) - np.pi))
    return np.array(lags)


def factor(case: str, period_steps: float) -> float | None:
    """The common frequency factor of ``case`` (None: none)."""
    if case == "fast":
        return period_steps / (period_steps - 4.0)
    if case == "slow":
        return period_steps / (period_steps + 5.0)
    return None


def run_case(
    kind: str, theta_deg: float, case: str, period_steps: float, periods: int
) -> tuple[np.ndarray, float]:
    """The outputs (steps, J) of one run and its period in steps (T/f)."""
    generator = make_generator(kind, J, 20.0, period_steps, theta_deg)
    common = factor(case, period_steps)
    period = period_steps if common is None else period_steps / common
    shift = 1.0 + SHIFT_RATE * np.arange(J)[None, :]
    shifted = round(SHIFT_PERIODS * period_steps)
    outputs = []
    for t in range(round(periods * period)):
        if common is not None:
            generator.modulate(frequency_scale=np.full((1, J), common))
        elif case == "shift" and t < shifted:
            generator.modulate(frequency_scale=shift)
        outputs.append(generator.step(t)[0])
    return np.array(outputs), period


def expected_deg(theta_deg: float, case: str, kind: str, period_steps: float) -> float:
    """The lag the generator should keep: θ, or θ moved by the shift (uncoupled only)."""
    if case == "shift" and kind == "matsuoka":
        return theta_deg + SHIFT_RATE * 360.0 * round(SHIFT_PERIODS * period_steps) / period_steps
    return theta_deg


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--generators", default="matsuoka,phase_oscillator,hopf")
    parser.add_argument("--lags", default="100,45,37,120", help="θ in degrees, comma-separated")
    parser.add_argument("--period", type=float, default=20.0, help="T in control steps")
    parser.add_argument("--periods", type=int, default=400)
    parser.add_argument("--window", type=int, default=20, help="periods per fitted sine")
    parser.add_argument("--skip", type=int, default=50, help="periods left out (transients)")
    args = parser.parse_args()
    print(f"T = {args.period:g} steps, sines fitted over {args.window} periods")
    print("| generator | θ (°) | case | expected lag (°) | least lag (°) | largest lag (°) |")
    print("| --- | --- | --- | --- | --- | --- |")
    for kind in args.generators.split(","):
        for theta in (float(x) for x in args.lags.split(",")):
            for case in CASES:
                outputs, period = run_case(kind, theta, case, args.period, args.periods)
                skip = round(args.skip * period)
                lags = fitted_lags_deg(outputs[skip:], period, round(args.window * period))
                expected = expected_deg(theta, case, kind, args.period)
                print(
                    f"| {kind} | {theta:g} | {case} | {expected:.2f} | {lags.min():.2f} | "
                    f"{lags.max():.2f} |",
                    flush=True,
                )


if __name__ == "__main__":
    run_script(main)
