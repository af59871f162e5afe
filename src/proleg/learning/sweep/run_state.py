"""The state of a sweep's run folder: new, to resume or finished, and whose run it holds."""

from __future__ import annotations

import shutil
from pathlib import Path

from proleg.config import ConfigError
from proleg.learning.run_folder import RunFolder
from proleg.learning.sweep.sweep_file import SweepError, Unit
from proleg.learning.trainer import resume_point


def folder_state(run_dir: Path, episodes: int) -> str:
    """What a run folder needs: "finished", "resume" (a run that stopped) or "new".

    A run is finished when its run.json says status "finished" with ``episodes_done`` equal
    to ``episodes`` and its policy.json exists; a folder without a readable run.json is new.
    """
    folder = RunFolder(run_dir)
    if not folder.run_json.is_file():
        return "new"
    try:
        info = folder.read_run_json()
    except ValueError:
        return "new"
    if (
        info.get("status") == "finished"
        and info.get("episodes_done") == episodes
        and folder.has_policy()
    ):
        return "finished"
    return "resume"


def start_episode(run_dir: Path) -> int:
    """The episode a resumed run continues from (``Trainer.resume``'s checkpoint, else 0)."""
    checkpoint = resume_point(run_dir, warn=lambda message: None)
    return checkpoint.episode if checkpoint else 0


def check_folder(unit: Unit, sweep_path: Path | None = None) -> str:
    """The folder's state, after checking that a run there is this cell's configuration.

    Raises:
        SweepError: the folder holds a run of another configuration (the sweep file changed).
    """
    state = folder_state(unit.run_dir, unit.cell.config.training.episodes)
    folder = RunFolder(unit.run_dir)
    if state != "new" and folder.has_config():
        try:
            same = folder.read_config() == unit.cell.seeded(unit.seed)
        except ConfigError:
            same = False
        if not same:
            raise SweepError(
                f"{unit.run_dir}: holds a run of another configuration than cell "
                f"'{unit.cell.name}' of {sweep_path or 'the sweep'} (was the sweep file "
                "changed, or a default of proleg since that run was made?); give "
                "another --out, or continue that run with proleg train --resume"
            )
    return state


def clear_folder(run_dir: Path) -> None:
    """Remove what an earlier, broken start left in a sweep's run folder."""
    folder = RunFolder(run_dir)
    for name in RunFolder.FILES:
        (folder.path / name).unlink(missing_ok=True)
    shutil.rmtree(folder.checkpoints, ignore_errors=True)
