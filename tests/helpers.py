"""Helpers shared by test modules (pytest puts this folder on ``sys.path``)."""

import hashlib
from pathlib import Path


def folder_digest(folder: Path) -> str:
    """A hash of every file (names and contents) under ``folder``."""
    digest = hashlib.sha256()
    for path in sorted(p for p in folder.rglob("*") if p.is_file()):
        digest.update(str(path.relative_to(folder)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()
