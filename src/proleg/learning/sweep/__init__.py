"""Sweeps: a grid of configurations, each trained for several seeds, resumable.

A sweep file (TOML) names a scenario, the seeds, overrides applied to every cell (``[set]``)
and a grid (``[grid]``) whose cartesian product gives the cells. Every (cell, seed) is a
normal proleg run folder written by :class:`~proleg.learning.trainer.Trainer`, so
``proleg evaluate`` and ``proleg plot`` take it as it is::

    OUT/
        sweep.toml          the sweep file as last run
        cells.json          cell name -> its grid values and overrides
        sweep.json          status of every (cell, seed): finished, failed (with the error),
                            pending, running or interrupted
        summary.csv         one row per cell (see ``CellSummary``)
        summary.json        the same with every seed's numbers and errors
        <cell>/<scenario>__<seed>/   the run folders
        <cell>/learning_curve.png    mean and 95 % band over the cell's finished seeds

Cells are named from their grid values, ``key=value`` joined by commas with the last part of
each dotted key (``noise_hold_steps=20,baseline=moving_average``); the full dotted key is
used where two keys end alike, and ``cell_00``, ``cell_01``, ... where names would collide
or grow too long. ``cells.json`` always maps the names to the values. An empty grid is one
cell, ``base``.

Two backends run the (cell, seed) pairs that are not finished yet:

- ``local``: each cell's seeds train as one lockstep batch (one batched MuJoCo simulation,
  one thread per core), cells one after the other;
- ``ray``: one Ray task (one CPU) per (cell, seed), each a single-seed trainer; the run
  folders are bit-identical to the local backend's (lockstep seeds equal single-seed runs).

Rerunning a sweep skips finished runs, resumes unfinished ones from their newest valid
checkpoint and starts missing ones; a run that fails is recorded and does not stop the rest.

The package, one module per concept (in import order):

- ``sweep_file``: the sweep file, its cells and their names (``load_sweep``);
- ``run_state``: the state of a (cell, seed)'s run folder;
- ``training``: training one run, or one lockstep batch, to the end;
- ``status``: ``sweep.json`` and the progress listener;
- ``backends``: the ``local`` and ``ray`` backends;
- ``summary``: summary.csv and summary.json;
- ``runner``: ``run_sweep``, all of it.
"""

from proleg.learning.sweep.backends import LocalBackend, RayBackend
from proleg.learning.sweep.runner import SweepResult, choose_backend, prepare, run_sweep
from proleg.learning.sweep.status import SweepListener, SweepStatus
from proleg.learning.sweep.summary import FINAL_EPISODES, CellSummary, SeedSummary
from proleg.learning.sweep.sweep_file import (
    BACKENDS,
    Cell,
    Sweep,
    SweepError,
    Unit,
    cell_names,
    load_sweep,
)
from proleg.learning.sweep.training import Outcome

__all__ = [
    "BACKENDS",
    "FINAL_EPISODES",
    "Cell",
    "CellSummary",
    "LocalBackend",
    "Outcome",
    "RayBackend",
    "SeedSummary",
    "Sweep",
    "SweepError",
    "SweepListener",
    "SweepResult",
    "SweepStatus",
    "Unit",
    "cell_names",
    "choose_backend",
    "load_sweep",
    "prepare",
    "run_sweep",
]
