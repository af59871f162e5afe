"""The lag between neighbouring joints that each ODE generator keeps, run alone for many periods.

Run:  python scripts/generator_lags.py [--generators matsuoka,hopf] [--lags 100,45,37,120]
                                        [--periods 400] [--skip 50]

For each generator (``make_generator`` at Table II's A = 20°, T = 20 steps) and each
commanded lag θ, the generator alone (no simulation) for ``--periods`` periods:

- ``free``: undriven;
- ``f = 1.25`` / ``f = 0.8``: under frequency feedback (``modulate(frequency_scale)``, the
  ``phase`` target) with the same factor on every joint: identical oscillators, so the lag
  should stay θ;
- ``shift``: every joint at f = 1 except that, for the first 5 periods, joint i runs at
  f_i = 1 + 0.02 (i - 1): the lag between joints i and i+1 should then move by
  0.02 · 2π · 5 rad = 36° and stay there (θ + 36°), for oscillators that are not coupled
  (Matsuoka's); the coupled chains pull it back to θ.

The lag is read from each joint's first harmonic over every window of one period (its
phase in the discrete Fourier transform of the window's T/f samples; exact for a sine, and
off by the aliased harmonics T/f ± 1 for another waveform), joint i+1's phase minus joint
i's, wrapped to (-180°, 180°]. Printed: the least and the largest lag over the windows
after the first ``--skip`` periods, over all neighbour pairs, and the expected lag.
"""

from __future__ import annotations

import argparse

import numpy as np

from proleg.control import make_generator
from proleg.shell.interrupts import run_script

T = 20
J = 6
SHIFT_PERIODS = 5
SHIFT_RATE = 0.02  # f_i - 1 = SHIFT_RATE (i - 1) during the shift


def window_lags_deg(outputs: np.ndarray, window: int) -> np.ndarray:
    """Lags between neighbours from the first harmonic per window, (windows, J - 1), degrees."""
    n = outputs.shape[0] // window
    windows = outputs[: n * window].reshape(n, window, -1)
    turn = np.exp(-2j * np.pi * np.arange(window) / window)[None, :, None]
    phase = np.angle((windows * turn).sum(axis=1))
    return np.rad2deg((np.diff(phase, axis=1) + np.pi) % (2 * np.pi) - np.pi)


def run_case(kind: str, theta_deg: float, case: str, periods: int) -> tuple[np.ndarray, int]:
    """The outputs (steps, J) of one run and its window (steps per period)."""
    generator = make_generator(kind, J, 20.0, T, theta_deg)
    factor = {"free": None, "f = 1.25": 1.25, "f = 0.8": 0.8, "shift": None}[case]
    window = T if factor is None else int(round(T / factor))
    shift = 1.0 + SHIFT_RATE * np.arange(J)[None, :]
    outputs = []
    for t in range(periods * window):
        if factor is not None:
            generator.modulate(frequency_scale=np.full((1, J), factor))
        elif case == "shift" and t < SHIFT_PERIODS * T:
            generator.modulate(frequency_scale=shift)
        outputs.append(generator.step(t)[0])
    return np.array(outputs), window


def expected_deg(theta_deg: float, case: str, kind: str) -> float:
    """The lag the generator should keep: θ, or θ + 36° after the shift (uncoupled only)."""
    if case == "shift" and kind == "matsuoka":
        return theta_deg + SHIFT_RATE * 360.0 * SHIFT_PERIODS
    return theta_deg


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--generators", default="matsuoka,phase_oscillator,hopf")
    parser.add_argument("--lags", default="100,45,37,120", help="θ in degrees, comma-separated")
    parser.add_argument("--periods", type=int, default=400)
    parser.add_argument("--skip", type=int, default=50, help="periods left out (transients)")
    args = parser.parse_args()
    print("| generator | θ (°) | case | expected lag (°) | least lag (°) | largest lag (°) |")
    print("| --- | --- | --- | --- | --- | --- |")
    for kind in args.generators.split(","):
        for theta in (float(x) for x in args.lags.split(",")):
            for case in ("free", "f = 1.25", "f = 0.8", "shift"):
                outputs, window = run_case(kind, theta, case, args.periods)
                lags = window_lags_deg(outputs, window)[args.skip :]
                expected = expected_deg(theta, case, kind)
                print(
                    f"| {kind} | {theta:g} | {case} | {expected:g} | {lags.min():.2f} | "
                    f"{lags.max():.2f} |",
                    flush=True,
                )


if __name__ == "__main__":
    run_script(main)
