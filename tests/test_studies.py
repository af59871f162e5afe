"""proleg.learning.studies: the study summaries the scripts print."""

import pytest

from proleg.learning.studies import FINAL_EPISODES, quartiles, summarize_training


def test_quartiles_are_median_and_iqr_to_significant_digits():
    assert quartiles([]) == "-"
    assert quartiles([1, 2, 3, 4, 5]) == "3 [2, 4]"
    assert quartiles([0.123456, 0.2, 0.3], 2) == "0.2 [0.16, 0.25]"


def test_a_run_summary_counts_crossings_and_averages_the_last_episodes():
    metrics = [
        {"episode": str(e), "crossed": str(e in (5, 9)), "reward": str(e), "distance_m": "0.5"}
        for e in range(1, 31)
    ]
    summary = summarize_training(metrics)
    assert summary.episodes == 30 and summary.crossing_episodes == (5, 9)
    assert summary.first_crossing == 5 and summary.best_reward == 30
    assert summary.final_reward == pytest.approx(sum(range(31 - FINAL_EPISODES, 31)) / 20)
    assert summarize_training(metrics[:3]).first_crossing is None
