"""Bad inputs of issue 25: each is one line on standard error, exit status 2, nothing written.

Checked as in ``test_misuse.py``: ``main`` returns 2 and standard error holds exactly one
line, ``proleg <command>: error: ...``, naming the input.
"""

from __future__ import annotations

from proleg.shell.cli import main


def _refused(capsys, argv: list[str], *needles: str) -> str:
    """Run ``proleg argv``; check it is refused with one line containing ``needles``."""
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"proleg {argv[0]}: error: "), err
    for needle in needles:
        assert needle in lines[0], err
    return lines[0]


def test_too_many_seeds_says_so_with_the_limit(capsys, tmp_path):
    line = _refused(capsys, ["train", "--seeds", "0-1000", "--out", str(tmp_path / "x")])
    assert "at most 1000 seeds" in line and "got 1001" in line, line
    assert "expected e.g." not in line
    line = _refused(capsys, ["train", "--seeds", "0-999,2000-2999"], "at most 1000 seeds")
    assert "got 2000" in line
    _refused(capsys, ["train", "--seeds", "0-x"], "--seeds '0-x'", "expected e.g. 0-9")
    assert not (tmp_path / "x").exists()


def test_an_unknown_key_of_another_section_points_there(capsys):
    line = _refused(capsys, ["config", "--show", "--set", "terrain.friction=0"])
    assert "unknown key 'terrain.friction'" in line and "did you mean robot.friction?" in line
    show = ["config", "--show", "--set"]
    _refused(capsys, [*show, "physics.steps=3"], "did you mean episode.steps?")
    _refused(capsys, [*show, "robot.kind=x"], "terrain.kind or learner.kind")
    # a near name of the same section is still suggested as before
    _refused(capsys, [*show, "terrain.heigth_m=0"], "did you mean 'height_m'")
