"""Output files written whole or not at all: a temporary file, then one rename.

Every file the project writes for the user (figures, videos, exports, run-folder records,
the study scripts' CSVs) goes through ``atomic_output``, so that Ctrl-C, SIGTERM or an
error while it is written leaves the file that was there before untouched, never a
shorter video or half a CSV. It lives in ``proleg.formats``, just above ``proleg.control``,
so that every layer above it and the scripts under ``scripts/`` can use it.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import shutil
from collections.abc import Iterator
from pathlib import Path

#: The longest file name most filesystems take (bytes).
_NAME_MAX = 255


def temporary_name(path: Path) -> Path:
    """A fresh hidden name next to ``path`` that ends in ``path``'s suffix.

    ``.NAME.tmp-PID-RANDOM.SUFFIX``: in the same folder (so that the rename is atomic), and
    with the same suffix (matplotlib's ``savefig`` and imageio choose the format by it).
    """
    tag = f"{os.getpid()}-{secrets.token_hex(4)}"
    name = f".{path.name}.tmp-{tag}{path.suffix}"
    if len(name.encode()) > _NAME_MAX:
        name = f".tmp-{tag}{path.suffix}"
    return path.with_name(name)


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike[str]) -> Iterator[Path]:
    """A temporary path for the block to write; it becomes ``path`` when the block ends.

    The block writes the file at the temporary path (``temporary_name``). When the block
    ends without an error the file replaces ``path`` in one ``os.replace`` (keeping the
    permissions of the file it replaces); on an error or an interrupt (Ctrl-C and SIGTERM
    included) the temporary file is removed and ``path`` stays as it was. A symbolic link
    is followed (its target is replaced). A ``path`` that exists and is not a regular file
    (``/dev/null``, a named pipe) is written directly: it cannot be replaced.

    Args:
        path: the file to write.

    Yields:
        The path to write to.
    """
    target = Path(path)
    if target.is_symlink():
        target = Path(os.path.realpath(target))
    if target.exists() and not target.is_file():
        yield target
        return
    temporary = temporary_name(target)
    try:
        yield temporary
        if target.exists():
            with contextlib.suppress(OSError):
                shutil.copymode(target, temporary)
        os.replace(temporary, target)
    except BaseException:
        with contextlib.suppress(OSError):
            temporary.unlink()
        raise


def write_text_atomically(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` to ``path`` through ``atomic_output``; the path."""
    with atomic_output(path) as temporary:
        temporary.write_text(text)
    return Path(path)
