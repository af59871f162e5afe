"""scripts/compare_cells.py: the docs' comparison tables from a sweep folder, checked by hand."""

import csv
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "compare_cells.py"
METRICS = ["episode", "reward", "distance_m", "crossed", "wall_s"]


def _run(folder: Path, rows: list[tuple[float, float, bool]]) -> None:
    folder.mkdir(parents=True)
    with open(folder / "metrics.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(METRICS)
        for episode, (reward, distance, crossed) in enumerate(rows, 1):
            writer.writerow([episode, reward, distance, crossed, 60.0])


def test_a_cell_row_counts_crossings_stuck_episodes_and_perturbed_worlds(tmp_path):
    sweep = tmp_path / "sweep"
    _run(sweep / "a" / "climb__0", [(0.1, 0.5, False), (0.2, 1.5, False), (0.6, 5.0, True)])
    _run(sweep / "a" / "climb__1", [(0.1, 0.4, False), (0.1, 0.9, False), (0.3, 2.0, False)])
    perturbed = tmp_path / "worlds.csv"
    with open(perturbed, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["controller", "world", "crossed", "steps_to_cross", "reward"])
        writer.writerow(["runs/sweep/a/climb__0", 0, True, 3000, 0.7])
        writer.writerow(["runs/sweep/a/climb__0", 1, True, 3400, 0.6])
        writer.writerow(["runs/sweep/a/climb__1", 0, False, "", 0.3])
        writer.writerow(["runs/sweep/a/climb__1", 1, True, 3100, 0.65])
    prefix = tmp_path / "out"
    command = [sys.executable, str(SCRIPT), str(sweep), "--perturbed", str(perturbed),
               "--csv-prefix", str(prefix)]  # fmt: skip
    done = subprocess.run(command, capture_output=True, text=True, timeout=60, check=True)
    row = done.stdout.strip().splitlines()[-1]
    # 1 of 2 seeds crossed, first at episode 3; 3 of 4 worlds, 2 of them within 3200 steps
    assert row.startswith("| a | 1 / 2 | 3 [3, 3] |")
    assert "| 3 / 4 | 2 / 4 | 3100 | 0.5 [0.4, 0.6] |" in row  # world 0's rewards 0.7, 0.3
    seeds = list(csv.DictReader(open(f"{prefix}_a.csv")))
    assert [s["first_crossing"] for s in seeds] == ["3", ""]
    assert [s["stuck_share"] for s in seeds] == ["0.333", "0.667"]  # distance < 1.0 m
    assert [s["final_reward"] for s in seeds] == ["0.3", "0.1667"]
    assert [s["nominal_crossed"] for s in seeds] == ["True", "False"]
    assert [s["nominal_reward"] for s in seeds] == ["0.7", "0.3"]
    assert [s["perturbed_crossed"] for s in seeds] == ["2", "1"]


def test_a_cell_of_links_finds_the_worlds_of_the_runs_they_link_to(tmp_path):
    _run(tmp_path / "study" / "climb__0", [(0.1, 0.5, False), (0.6, 5.0, True)])
    (tmp_path / "cmp" / "a").mkdir(parents=True)
    (tmp_path / "cmp" / "a" / "climb__0").symlink_to(tmp_path / "study" / "climb__0")
    perturbed = tmp_path / "worlds.csv"
    with open(perturbed, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["controller", "world", "crossed", "steps_to_cross", "reward"])
        writer.writerow(["runs/study/climb__0", 0, True, 3000, 0.7])
    command = [sys.executable, str(SCRIPT), str(tmp_path / "cmp"), "--perturbed", str(perturbed)]
    done = subprocess.run(command, capture_output=True, text=True, timeout=60, check=True)
    assert "| 1 / 1 | 1 / 1 | 3000 | 0.7 [0.7, 0.7] |" in done.stdout.strip().splitlines()[-1]


def test_reward_at_is_the_mean_of_the_twenty_episodes_up_to_it(tmp_path):
    rewards = [(float(k), 0.5, False) for k in range(1, 31)]  # episode k has reward k
    _run(tmp_path / "sweep" / "a" / "climb__0", rewards)
    prefix = tmp_path / "out"
    command = [sys.executable, str(SCRIPT), str(tmp_path / "sweep"), "--csv-prefix", str(prefix),
               "--reward-at", "25", "--reward-at", "10", "--reward-at", "31"]  # fmt: skip
    subprocess.run(command, capture_output=True, text=True, timeout=60, check=True)
    (seed,) = csv.DictReader(open(f"{prefix}_a.csv"))
    assert seed["reward_at_25"] == "15.5"  # episodes 6..25
    assert seed["reward_at_10"] == "5.5"  # the 10 there are
    assert seed["reward_at_31"] == ""  # not reached
    assert seed["final_reward"] == "20.5"  # episodes 11..30


def test_reward_at_refuses_an_episode_below_one(tmp_path):
    command = [sys.executable, str(SCRIPT), str(tmp_path), "--reward-at", "0"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "--reward-at N" in done.stderr
