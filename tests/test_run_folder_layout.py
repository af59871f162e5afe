"""One type owns the run folder's layout: ``RunFolder``; no other module spells its names."""

import re
from pathlib import Path

from proleg.learning.run_folder import RunFolder, read_metrics

REPOSITORY = Path(__file__).parents[1]
#: The only module that may write a run folder file's name as a string literal.
OWNER = Path("src/proleg/learning/run_folder.py")
#: A name of the layout as a string literal, in either quote.
LITERAL = re.compile(r"""(["'])(config\.toml|metrics\.csv|run\.json|policy\.json)\1""")


def _sources() -> list[Path]:
    return sorted(
        path.relative_to(REPOSITORY)
        for folder in ("src", "scripts")
        for path in (REPOSITORY / folder).rglob("*.py")
    )


def test_no_module_but_the_run_folder_spells_the_layout():
    found = [
        f"{path}:{number}: {line.strip()}"
        for path in _sources()
        if path != OWNER
        for number, line in enumerate((REPOSITORY / path).read_text().splitlines(), 1)
        if LITERAL.search(line)
    ]
    assert not found, "use RunFolder's names, not literals:\n" + "\n".join(found)


def test_the_check_sees_the_sources_and_a_literal():
    assert OWNER in _sources()
    assert LITERAL.search('x = run / "metrics.csv"')
    assert LITERAL.search("x = run / 'policy.json'")
    assert not LITERAL.search('"no metrics.csv yet"')


def test_the_folder_names_each_file(tmp_path):
    folder = RunFolder(tmp_path)
    assert folder.config == tmp_path / "config.toml"
    assert folder.run_json == tmp_path / "run.json"
    assert folder.metrics == tmp_path / "metrics.csv"
    assert folder.policy == tmp_path / "policy.json"
    assert folder.checkpoints == tmp_path / "checkpoints"
    assert folder.figures == tmp_path / "figures"
    assert folder.lock == tmp_path / ".lock"
    assert set(RunFolder.FILES) <= set(RunFolder.NAMES)


def test_the_folder_reads_and_writes_its_files(tmp_path):
    folder = RunFolder(tmp_path)
    assert not folder.is_run() and not folder.has_config() and not folder.has_policy()
    folder.write_run_json({"seed": 3, "status": "running"})
    assert folder.is_run()
    assert folder.read_run_json() == {"seed": 3, "status": "running"}
    assert [p.name for p in tmp_path.iterdir()] == ["run.json"]  # no temporary file left
    folder.metrics.write_text("episode,reward,wall_s\n1,0.5,2.0\n2,0.7,\n")
    assert folder.read_metrics() == read_metrics(folder.metrics)
    assert [row["episode"] for row in folder.read_metrics()] == ["1"]  # complete rows only
