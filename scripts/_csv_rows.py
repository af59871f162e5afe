"""What the study scripts share: their rows written to a CSV file.

The scripts import it as a sibling module (``python scripts/NAME.py`` puts scripts/ on
``sys.path``).
"""

from __future__ import annotations

import csv
import sys

from proleg.formats.atomic_write import atomic_output


def write_rows(path: str, rows: list[dict[str, object]]) -> None:
    """``rows`` to the CSV file ``path`` (the first row's keys as the header, "\\n" line
    ends), then "wrote PATH" on stderr."""
    with atomic_output(path) as temporary, open(temporary, "w", newline="") as handle:
        writer = csv.DictWriter(handle, list(rows[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
    print(f"wrote {path}", file=sys.stderr)
