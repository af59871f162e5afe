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


def test_scales_are_a_range_with_its_end_or_a_list():
    from proleg.learning.studies import parse_scales

    assert parse_scales("0:1:0.5").tolist() == [0.0, 0.5, 1.0]
    assert parse_scales("0,1.25").tolist() == [0.0, 1.25]
    with pytest.raises(ValueError, match="STEP > 0"):
        parse_scales("1:0:0.1")


def test_a_checkpoint_curve_without_a_checkpoint_says_so(tmp_path):
    from proleg.config import dumps, load_config
    from proleg.learning.studies import checkpoint_curve

    run = tmp_path / "run"
    run.mkdir()
    (run / "config.toml").write_text(dumps(load_config("climb")))
    with pytest.raises(ValueError, match="no checkpoint at a multiple of 50"):
        checkpoint_curve([run], 50)
