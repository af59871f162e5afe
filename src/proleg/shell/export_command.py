"""``proleg export``: the trained controller as C99, MicroPython or JSON (``proleg.export``)."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from proleg.shell.arguments import UsageError


def control_step_s(run_config: Path | None) -> float | None:
    """The control step a policy was trained at: its run's, else the default configuration's.

    None (the export then names no control step) where the run's config.toml cannot be read.
    """
    from proleg.config import ConfigError, load_config, read_config

    try:  # a run folder's resolved configuration, read as resume reads it
        config = load_config() if run_config is None else read_config(run_config)
        return float(config.physics.control_step_s)
    except ConfigError as error:
        print(f"proleg export: note: no control step written ({error})", file=sys.stderr)
        return None


def output_folder(text: str) -> Path:
    """``-o``'s folder, refused before any work if it is a file or cannot be one."""
    if not text:
        raise UsageError("-o: give a folder for the export")
    if "\0" in text:
        raise UsageError(f"-o {text}: not a usable folder name (a NUL character)")
    folder = Path(text)
    if folder.exists() and not folder.is_dir():
        raise UsageError(f"-o {folder}: a file, not a folder; give a folder for the export")
    blocking = next((p for p in folder.parents if p.exists() and not p.is_dir()), None)
    if blocking is not None:
        raise UsageError(f"-o {folder}: {blocking} is a file, not a folder")
    return folder


def cmd_export(args: argparse.Namespace) -> int:
    """Write the export of a run's policy (or a policy file) into a folder."""
    from proleg.export.model import ExportRefused
    from proleg.export.targets import export_files, write_files
    from proleg.formats.policy_file import PolicyFileError
    from proleg.shell.commands import resolve_policy

    policy, run_config = resolve_policy(args.policy)
    if args.precision is not None and args.to != "c":
        why = {"micropython": "it computes in the interpreter's float", "json": "it holds float64"}
        raise UsageError(f"--precision applies to --target c only ({why[args.to]})")
    _check_reach(policy, args.max_angle_deg)
    folder = output_folder(args.out)
    try:
        files = export_files(
            policy, args.to, args.precision or "double", control_step_s(run_config)
        )
    except (PolicyFileError, ExportRefused) as error:
        raise UsageError(str(error)) from None
    try:
        written = write_files(folder, files)
    except OSError as error:
        raise UsageError(f"-o {folder}: cannot write it ({error.strerror or error})") from None
    for path in written:
        print(f"wrote {path}", file=sys.stderr)
    return 0


def _check_reach(policy: Path, max_angle_deg: float) -> None:
    """Refuse a controller whose targets can pass the servos' range (|φ| ≤ A + |Ω| ≤ 2A)."""
    from proleg.formats.policy_file import PolicyFileError, load_policy

    if not math.isfinite(max_angle_deg) or not 0 < max_angle_deg <= 180:
        raise UsageError(f"--max-angle-deg must be in (0, 180], got {max_angle_deg}")
    try:
        amplitude_deg = load_policy(policy).controller.amplitude_deg
    except PolicyFileError as error:
        raise UsageError(str(error)) from None
    if 2 * amplitude_deg > max_angle_deg + 1e-9:
        raise UsageError(
            f"{policy}: amplitude {amplitude_deg:g}° commands joint targets up to "
            f"{2 * amplitude_deg:g}° (A + |Ω| ≤ 2A), beyond --max-angle-deg {max_angle_deg:g} "
            "(a standard RC servo's ±90°; proleg drive refuses it too); raise "
            "--max-angle-deg if your servos reach further"
        )


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``export``."""
    export = sub.add_parser(
        "export",
        help="the trained controller as C99, MicroPython or JSON, for a robot",
        description="Write the deterministic controller of a policy (generators, sensor filter, "
        "behaviour adapter, network without its Gaussian units) with its weights as constants: "
        "--target c: proleg_controller.h and .c (C99, no allocation); micropython: "
        "proleg_controller.py (imports only math); json: proleg_controller.json (weights, "
        "constants, the step, test vectors). docs/hardware.md says how to use them.",
    )
    export.add_argument("policy", metavar="RUN|POLICY", help="a run folder or a policy file")
    export.add_argument(
        "--max-angle-deg",
        type=float,
        default=90.0,
        help="the servos' range: a controller whose targets can pass ±this is refused "
        "(default 90, a standard RC servo)",
    )
    export.add_argument(
        "--target",
        dest="to",
        required=True,
        choices=("c", "micropython", "json"),
        help="what to write",
    )
    export.add_argument(
        "-o", "--out", required=True, metavar="DIR", help="the folder to write into (created)"
    )
    export.add_argument(
        "--precision",
        choices=("double", "float"),
        help="the C export's arithmetic (default double; float for a single-precision FPU)",
    )
    export.set_defaults(func=cmd_export)
