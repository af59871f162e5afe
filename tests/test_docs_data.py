"""The data behind the docs: one folder per study under docs/data/, each with a manifest.

Every CSV lies in ``docs/data/<study>/`` (none at ``docs/`` top level), and that folder's
``MANIFEST.md`` names it by its full name in backticks, so that grepping for a file's name
finds the manifest, which names the command that wrote it. A manifest names no file its
folder lacks, names the MuJoCo version of a lock in ``requirements/``, and every path under
``docs/data/`` that the docs, the README or the scripts cite exists.
"""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
DOCS = ROOT / "docs"
DATA = DOCS / "data"
#: a file name in backticks, without a folder: the files a manifest lists
NAMED = re.compile(r"`([\w.-]+\.csv)`")
#: a path under docs/data/ as the text cites it, up to a template's <cell> or ${P}
CITED = re.compile(r"docs/data/[\w./-]*[\w/]")
MUJOCO = re.compile(r"MuJoCo (\d+\.\d+\.\d+)")
LOCK_NAMED = re.compile(r"requirements/[\w.-]+\.txt")

STUDIES = sorted(path for path in DATA.iterdir() if path.is_dir())


def test_no_csv_at_the_top_of_docs():
    assert not sorted(p.name for p in DOCS.glob("*.csv")), "move it to docs/data/<study>/"


def test_every_csv_lies_in_a_study_folder():
    misplaced = [p for p in DATA.rglob("*.csv") if p.parent.parent != DATA]
    assert not misplaced, "docs/data/<study>/<file>.csv only:\n" + "\n".join(map(str, misplaced))


def test_there_are_studies():
    assert len(STUDIES) > 10


@pytest.mark.parametrize("study", STUDIES, ids=lambda path: path.name)
def test_the_manifest_names_each_file_of_its_folder_and_no_other(study):
    manifest = study / "MANIFEST.md"
    assert manifest.is_file(), f"docs/data/{study.name} has no MANIFEST.md"
    named = set(NAMED.findall(manifest.read_text(encoding="utf-8")))
    present = {p.name for p in study.glob("*.csv")}
    assert present, f"docs/data/{study.name} holds no CSV"
    assert not present - named, f"not named in its MANIFEST.md: {sorted(present - named)}"
    assert not named - present, f"MANIFEST.md names files that are not there: {named - present}"


def _mujoco_pin(path: Path) -> str | None:
    for line in path.read_text().splitlines():
        if line.startswith("mujoco=="):
            return line.split("==", 1)[1].strip()
    return None


@pytest.mark.parametrize("study", STUDIES, ids=lambda path: path.name)
def test_the_manifest_names_the_mujoco_of_the_lock_it_names(study):
    text = (study / "MANIFEST.md").read_text(encoding="utf-8")
    versions = set(MUJOCO.findall(text))
    locks = set(LOCK_NAMED.findall(text))
    assert versions and locks, "a manifest names its MuJoCo version and the lock that has it"
    pinned = {_mujoco_pin(ROOT / lock) for lock in locks if (ROOT / lock).is_file()}
    assert versions <= pinned, f"MuJoCo {sorted(versions)}, the locks named pin {pinned}"


def _citing_files():
    yield ROOT / "README.md"
    yield from sorted(DOCS.rglob("*.md"))
    for folder in ("scripts", "src", "tests", "benchmarks", "examples"):
        yield from sorted((ROOT / folder).rglob("*.py"))
        yield from sorted((ROOT / folder).rglob("*.toml"))


def test_every_path_cited_under_docs_data_exists():
    missing = []
    for path in _citing_files():
        for i, line in enumerate(path.read_text(encoding="utf-8").splitlines()):
            for cited in CITED.findall(line):
                target = ROOT / cited
                # a --csv-prefix or a template (PREFIX_<cell>.csv) names the files it begins
                begun = target.parent.is_dir() and any(
                    p.name.startswith(target.name) for p in target.parent.iterdir()
                )
                if not (target.exists() or begun):
                    missing.append(f"{path.relative_to(ROOT)}:{i + 1}: {cited}")
    assert not missing, "cited but absent:\n" + "\n".join(missing)


def test_the_index_lists_every_study():
    index = (DOCS / "README.md").read_text(encoding="utf-8")
    unlisted = [s.name for s in STUDIES if f"`data/{s.name}/`" not in index]
    assert not unlisted, f"docs/README.md's table lacks: {unlisted}"
