"""``proleg export``'s targets: which files each writes, and writing them."""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

from proleg.export.c_target import PRECISIONS, Precision, c_files
from proleg.export.json_target import DOCUMENT_NAME, json_document
from proleg.export.micropython_target import MODULE_NAME, micropython_module
from proleg.export.model import export_model
from proleg.formats.atomic_write import write_text_atomically
from proleg.formats.policy_file import load_policy

TARGETS = ("c", "micropython", "json")


def export_files(
    policy_path: str | os.PathLike[str],
    target: str,
    precision: Precision = "double",
    control_step_s: float | None = None,
) -> dict[str, str]:
    """File name → text of the export of a policy file.

    Args:
        policy_path: a policy file (``proleg.formats.policy_file``).
        target: "c", "micropython" or "json".
        precision: "double" or "float" (the C target's arithmetic).
        control_step_s: the control step it was trained at (written as a constant), or None.

    Raises:
        PolicyFileError: the policy file cannot be read.
        ExportRefused: the policy uses an option the export does not cover.
        ValueError: an unknown target or precision.
    """
    if target not in TARGETS:
        raise ValueError(f"target must be one of {', '.join(TARGETS)}, got {target!r}")
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {', '.join(PRECISIONS)}, got {precision!r}")
    path = Path(policy_path)
    policy_file = load_policy(path)
    source = {
        "policy_file": str(path),
        "policy_sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
        "metadata": policy_file.metadata,
    }
    model = export_model(policy_file, control_step_s, source)
    if target == "c":
        return c_files(model, precision)
    if target == "micropython":
        return {MODULE_NAME: micropython_module(model)}
    document = json_document(model, policy_file)
    return {DOCUMENT_NAME: json.dumps(document, indent=1) + "\n"}


def write_files(folder: Path, files: dict[str, str]) -> list[Path]:
    """Write each file into ``folder`` atomically (a temporary file, then a rename)."""
    folder.mkdir(parents=True, exist_ok=True)
    return [write_text_atomically(folder / name, text) for name, text in files.items()]
