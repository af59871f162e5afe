"""The C export's step: time per step on this machine, and code and data size.

Run:  python benchmarks/bench_export_c.py [--policy POLICY] [--steps 1000000] [--repeats 5]

Exports the policy (default: the trained policy of ``tests/data/run_before_task_refactor``)
in double and in float, compiles each with ``gcc -std=c99 -O2`` (the controller its own
translation unit, so that the step is not inlined into the loop) and times ``--steps``
calls of ``proleg_step`` on 4000 synthetic steps of pad forces, cycled; the median of
``--repeats`` runs. Beside it, for scale: ``proleg.control``'s ``Controller.step`` (numpy,
B = 1) and the MicroPython module under CPython.

Sizes: ``size`` of ``proleg_controller.o`` (text includes the weights, which are
``static const``: .rodata) and ``sizeof(proleg_state)``. Where ``arm-none-eabi-gcc`` is
installed (Debian's ``gcc-arm-none-eabi``), the same for a Cortex-M4 (``-mcpu=cortex-m4
-mthumb -O2 -c``, soft float) and a Cortex-M4F (``-mfloat-abi=hard -mfpu=fpv4-sp-d16``), and
what linking the step into a program adds to its flash with newlib's libm (sin, tanh).
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import platform
import shutil
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from proleg.export.model import export_model, reference_joint_targets, synthetic_pad_forces
from proleg.export.targets import export_files, write_files
from proleg.formats.policy_file import load_policy

DEFAULT_POLICY = Path(__file__).parent.parent / "tests/data/run_before_task_refactor/policy.json"

TIMER = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "proleg_controller.h"

#define N_FORCE_STEPS 4000

static proleg_real forces[N_FORCE_STEPS][PROLEG_N_PADS];

int main(int argc, char **argv)
{
    long steps = argc > 1 ? atol(argv[1]) : 1000000L;
    double read[PROLEG_N_PADS];
    for (int t = 0; t < N_FORCE_STEPS; ++t) {
        if (fread(read, sizeof(double), PROLEG_N_PADS, stdin) != PROLEG_N_PADS) {
            return 1;
        }
        for (int i = 0; i < PROLEG_N_PADS; ++i) {
            forces[t][i] = (proleg_real)read[i];
        }
    }
    proleg_state state;
    proleg_real targets[PROLEG_N_JOINTS];
    double checksum = 0.0;
    struct timespec start, stop;
    proleg_init(&state);
    clock_gettime(CLOCK_MONOTONIC, &start);
    for (long t = 0; t < steps; ++t) {
        proleg_step(&state, forces[t % N_FORCE_STEPS], targets);
        checksum += (double)targets[t % PROLEG_N_JOINTS];
    }
    clock_gettime(CLOCK_MONOTONIC, &stop);
    double seconds = (double)(stop.tv_sec - start.tv_sec)
        + 1e-9 * (double)(stop.tv_nsec - start.tv_nsec);
    printf("%.6f %.17g %zu\n", seconds, checksum, sizeof(proleg_state));
    return 0;
}
"""

FIRMWARE = r"""
#include "proleg_controller.h"

volatile proleg_real pads[PROLEG_N_PADS];
volatile proleg_real out[PROLEG_N_JOINTS];

int main(void)
{
#ifdef WITH_STEP
    static proleg_state state;
    proleg_real in[PROLEG_N_PADS], targets[PROLEG_N_JOINTS];
    proleg_init(&state);
    for (;;) {
        for (int i = 0; i < PROLEG_N_PADS; ++i) {
            in[i] = pads[i];
        }
        proleg_step(&state, in, targets);
        for (int j = 0; j < PROLEG_N_JOINTS; ++j) {
            out[j] = targets[j];
        }
    }
#else
    for (;;) {
        out[0] = pads[0];
    }
#endif
}
"""

ARM = ["-mcpu=cortex-m4", "-mthumb", "-O2"]
ARM_FLOAT_ABI = {"soft": [], "M4F": ["-mfloat-abi=hard", "-mfpu=fpv4-sp-d16"]}


def run(command: list[str], **kwargs) -> subprocess.CompletedProcess:
    done = subprocess.run(command, capture_output=True, text=True, **kwargs)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed:\n{done.stderr}")
    return done


def berkeley_size(size_tool: str, path: Path) -> tuple[int, int, int]:
    """(text, data, bss) of an object or executable (``size``'s Berkeley format)."""
    line = run([size_tool, str(path)]).stdout.splitlines()[1].split()
    return int(line[0]), int(line[1]), int(line[2])


def time_c(folder: Path, forces: np.ndarray, steps: int, repeats: int) -> tuple[float, int]:
    """(median ns per step, sizeof(proleg_state)) of the compiled export in ``folder``."""
    (folder / "timer.c").write_text(TIMER)
    binary = folder / "timer"
    run(
        [
            "gcc",
            "-std=c99",
            "-O2",
            "-c",
            str(folder / "proleg_controller.c"),
            "-o",
            str(folder / "proleg_controller.o"),
        ]
    )
    run(
        [
            "gcc",
            "-std=c99",
            "-O2",
            str(folder / "timer.c"),
            str(folder / "proleg_controller.o"),
            "-o",
            str(binary),
            "-lm",
        ]
    )
    data = np.ascontiguousarray(forces, dtype=np.float64).tobytes()
    seconds, state_bytes = [], 0
    for _ in range(repeats):
        done = subprocess.run(
            [str(binary), str(steps)], input=data, capture_output=True, check=True
        )
        elapsed, _, state = done.stdout.decode().split()
        seconds.append(float(elapsed))
        state_bytes = int(state)
    return statistics.median(seconds) / steps * 1e9, state_bytes


def arm_sizes(folder: Path) -> dict[str, tuple]:
    """Per float ABI: the object's (text, data, bss) and what linking the step adds."""
    sizes = {}
    (folder / "firmware.c").write_text(FIRMWARE)
    for abi, flags in ARM_FLOAT_ABI.items():
        obj = folder / f"controller_{abi}.o"
        run(
            [
                "arm-none-eabi-gcc",
                "-std=c99",
                *ARM,
                *flags,
                "-c",
                str(folder / "proleg_controller.c"),
                "-o",
                str(obj),
            ]
        )
        linked = []
        for with_step in (False, True):
            elf = folder / f"firmware_{abi}_{with_step}.elf"
            run(
                [
                    "arm-none-eabi-gcc",
                    "-std=c99",
                    *ARM,
                    *flags,
                    "--specs=nosys.specs",
                    "-ffunction-sections",
                    "-fdata-sections",
                    "-Wl,--gc-sections",
                    *(["-DWITH_STEP"] if with_step else []),
                    "-I",
                    str(folder),
                    str(folder / "firmware.c"),
                    *([str(obj)] if with_step else []),
                    "-o",
                    str(elf),
                    "-lm",
                ]
            )
            linked.append(berkeley_size("arm-none-eabi-size", elf))
        added = tuple(b - a for a, b in zip(*linked, strict=True))
        sizes[abi] = (berkeley_size("arm-none-eabi-size", obj), added)
    return sizes


def python_step_us(policy_path: Path, forces: np.ndarray, folder: Path) -> tuple[float, float]:
    """µs per step of proleg.control (numpy) and of the MicroPython module under CPython."""
    policy_file = load_policy(policy_path)
    start = time.perf_counter()
    reference_joint_targets(policy_file, forces)
    numpy_us = (time.perf_counter() - start) / len(forces) * 1e6
    path = write_files(folder, export_files(policy_path, "micropython"))[0]
    spec = importlib.util.spec_from_file_location("bench_exported", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    controller, targets = module.Controller(), [0.0] * module.N_JOINTS
    rows = forces.tolist()
    start = time.perf_counter()
    for row in rows:
        controller.step(row, targets)
    return numpy_us, (time.perf_counter() - start) / len(rows) * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", type=Path, default=DEFAULT_POLICY)
    parser.add_argument("--steps", type=int, default=1_000_000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    if shutil.which("gcc") is None:
        raise SystemExit("no gcc on PATH")
    model = export_model(load_policy(args.policy))
    forces = synthetic_pad_forces(
        4000,
        model.n_pads,
        model.touch_threshold_n,
        model.window_steps,
        np.random.default_rng(0),
    )
    print(
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"{run(['gcc', '--version']).stdout.splitlines()[0]}; policy {args.policy}"
    )
    print(f"{args.steps} steps per run, median of {args.repeats} runs\n")
    print("| precision | ns per step | size .o text / data / bss (x86-64) | sizeof(proleg_state) |")
    print("| --- | ---: | --- | ---: |")
    with tempfile.TemporaryDirectory() as tmp:
        arm = {}
        for precision in ("double", "float"):
            folder = Path(tmp) / precision
            write_files(folder, export_files(args.policy, "c", precision))
            ns, state_bytes = time_c(folder, forces, args.steps, args.repeats)
            text, data, bss = berkeley_size("size", folder / "proleg_controller.o")
            print(f"| {precision} | {ns:.1f} | {text} / {data} / {bss} | {state_bytes} |")
            if shutil.which("arm-none-eabi-gcc"):
                arm[precision] = arm_sizes(folder)
        numpy_us, micropython_us = python_step_us(args.policy, forces, Path(tmp) / "mp")
        print(
            f"\nfor scale: proleg.control (numpy, B = 1) {numpy_us:.1f} µs per step; "
            f"the MicroPython module under CPython {micropython_us:.1f} µs per step"
        )
        if not arm:
            print("\narm-none-eabi-gcc not found: no Cortex-M sizes")
            return
        print(
            f"\n{run(['arm-none-eabi-gcc', '--version']).stdout.splitlines()[0]}, "
            f"{' '.join(ARM)} -c"
        )
        print(
            "\n| precision | float ABI | .o text / data / bss | linked: flash added (text + "
            "data) / RAM added (data + bss) |"
        )
        print("| --- | --- | --- | --- |")
        for precision, per_abi in arm.items():
            for abi, ((text, data, bss), added) in per_abi.items():
                flash, ram = added[0] + added[1], added[1] + added[2]
                print(f"| {precision} | {abi} | {text} / {data} / {bss} | {flash} / {ram} |")


if __name__ == "__main__":
    main()
