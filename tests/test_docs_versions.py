"""Every table of measurements in docs/ names the MuJoCo version it was measured with.

Issue 25: the line right above a table (blank lines aside) is an italic paragraph of its
own, ``*MuJoCo X.Y.Z ...*``, and X.Y.Z is the MuJoCo of one of ``requirements/``'s locks, so
that the lock that reproduces the table can be found. Tables that hold no measurements
(keys, options, protocol fields, files) are listed below by file and header row instead;
an entry whose table is gone fails, so that the list does not rot.
"""

import re
from pathlib import Path

ROOT = Path(__file__).parents[1]
DOCS = ROOT / "docs"
TAG = re.compile(r"^\*MuJoCo (\d+\.\d+\.\d+)\b.*\*$")
LOCK_NAMED = re.compile(r"requirements/[\w.-]+\.txt")

#: (file, header row) of the tables in docs/ that hold no measurements.
NOT_MEASUREMENTS = {
    (
        "feedback.md",
        "| `controller.generator` | equations | parameters (per control step) "
        "| integration per control step |",
    ),
    (
        "feedback.md",
        "| target | what it drives | gain (key, range, default) | τ key (default) | generators |",
    ),
    ("feedback.md", "| key (`[imu]`) | default | from |"),
    ("feedback.md", "| key | what |"),
    ("hardware.md", "| target | files | what they hold |"),
    ("hardware.md", "| part | meaning |"),
    ("hardware.md", "| kind | sent by | fields | meaning | reply |"),
    ("hardware.md", "| fault | what it is |"),
    (
        "learners.md",
        "| kind | what it is | one update | options (`learner.*` unless named) | example |",
    ),
    ("learners.md", "| `--learner` | what | = |"),
    ("README.md", "| folder | study | report |"),
    ("sweeps.md", "| column | meaning |"),
    ("testing.md", "| file | what it checks |"),
}


def _header(line: str) -> str:
    return " ".join(line.split())


_NOT_MEASUREMENTS = {(name, _header(header)) for name, header in NOT_MEASUREMENTS}


def _tables(path: Path):
    """(index of the header row, header row) of each table: a block of lines that start with |.

    Fenced code blocks are skipped.
    """
    lines = path.read_text(encoding="utf-8").splitlines()
    fenced = False
    for i, line in enumerate(lines):
        if line.lstrip().startswith(("```", "~~~")):
            fenced = not fenced
        elif not fenced and line.startswith("|") and not (i and lines[i - 1].startswith("|")):
            yield lines, i, _header(line)


def _all_tables():
    for path in sorted(DOCS.glob("*.md")):
        for lines, i, header in _tables(path):
            yield path.name, lines, i, header


def _tag_above(lines, i):
    """Index of the nearest non-blank line above line i, or None."""
    j = i - 1
    while j >= 0 and not lines[j].strip():
        j -= 1
    return j if j >= 0 else None


def _measurement_tables():
    for name, lines, i, header in _all_tables():
        if (name, header) not in _NOT_MEASUREMENTS:
            yield name, lines, i, header


def _mujoco_pin(path: Path) -> str | None:
    for line in path.read_text().splitlines():
        if line.startswith("mujoco=="):
            return line.split("==", 1)[1].strip()
    return None


def _lock_versions() -> dict[str, str]:
    """{requirements/<lock>: its MuJoCo} for each lock that pins MuJoCo."""
    locks = {}
    for path in sorted((ROOT / "requirements").glob("lock*.txt")):
        version = _mujoco_pin(path)
        if version:
            locks[f"requirements/{path.name}"] = version
    return locks


def test_docs_have_tables_to_check():
    tables = list(_all_tables())
    assert len(tables) > len(_NOT_MEASUREMENTS)


def test_every_table_of_measurements_names_its_mujoco_version():
    missing = []
    for name, lines, i, header in _measurement_tables():
        j = _tag_above(lines, i)
        if j is None or not TAG.match(lines[j].strip()):
            missing.append(f"docs/{name}:{i + 1}: {header[:80]}")
    assert not missing, (
        "tables without a '*MuJoCo X.Y.Z ...*' line right above them (or, if they hold no "
        "measurements, add them to NOT_MEASUREMENTS):\n" + "\n".join(missing)
    )


def test_the_version_line_is_a_paragraph_of_its_own():
    """A blank line on each side: neither read as the table's first row nor as the text's."""
    glued = []
    for name, lines, i, _ in _measurement_tables():
        j = _tag_above(lines, i)
        if j is None or not TAG.match(lines[j].strip()):
            continue  # the test above reports it
        if j != i - 2 or (j > 0 and lines[j - 1].strip()):
            glued.append(f"docs/{name}:{j + 1}")
    assert not glued, "version lines without a blank line above and below:\n" + "\n".join(glued)


def test_the_version_is_that_of_a_lock():
    locks = _lock_versions()
    assert locks, "no requirements/lock*.txt pins mujoco=="
    wrong = []
    for name, lines, i, _ in _measurement_tables():
        j = _tag_above(lines, i)
        match = TAG.match(lines[j].strip()) if j is not None else None
        if not match:
            continue  # reported above
        version = match.group(1)
        if version not in locks.values():
            wrong.append(f"docs/{name}:{j + 1}: MuJoCo {version}, no lock pins it")
        for lock in LOCK_NAMED.findall(lines[j]):
            if locks.get(lock) != version:
                wrong.append(f"docs/{name}:{j + 1}: {lock} does not pin MuJoCo {version}")
    assert not wrong, "\n".join(wrong)


def test_every_table_listed_as_no_measurement_exists():
    present = {(name, header) for name, _, _, header in _all_tables()}
    gone = sorted(_NOT_MEASUREMENTS - present)
    assert not gone, "NOT_MEASUREMENTS lists tables that docs/ no longer has:\n" + "\n".join(
        f"docs/{name}: {header}" for name, header in gone
    )
