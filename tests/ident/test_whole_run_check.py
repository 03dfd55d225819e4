"""Whole runs or segments: the validation parts' decision (ident.whole_run_check)."""

import numpy as np

from mbs_pendulum.ident.whole_run_check import log_ratio_summary, prefer_whole_runs


def test_a_clear_advantage_keeps_whole_runs() -> None:
    # every part predicted 12-18 % better (log ratios -0.12..-0.20, spread 0.02)
    assert prefer_whole_runs([-0.18, -0.13, -0.12, -0.20])


def test_a_majority_within_one_standard_error_keeps_the_segments() -> None:
    # 3 of 5 better, median -0.07, but the mean -0.05 lies within its standard error 0.11
    r = [-0.070, 0.239, -0.303, -0.330, 0.195]
    median, mean, se = log_ratio_summary(r)
    assert median < 0 and mean < 0 < mean + se
    assert not prefer_whole_runs(r)


def test_a_minority_keeps_the_segments_whatever_the_mean() -> None:
    # two large gains, three small losses: the median is above zero
    assert not prefer_whole_runs([-2.0, -2.0, 0.01, 0.02, 0.03])


def test_one_part_decides_by_its_sign_and_none_keeps_the_segments() -> None:
    assert prefer_whole_runs([-0.01]) and not prefer_whole_runs([0.01])
    assert not prefer_whole_runs([])
    assert log_ratio_summary([]) == (np.inf, np.inf, 0.0)


def test_the_standard_error_is_that_of_the_mean() -> None:
    r = np.array([0.1, -0.3, 0.2, -0.4])
    _, mean, se = log_ratio_summary(list(r))
    assert mean == r.mean() and np.isclose(se, r.std(ddof=1) / 2.0, rtol=1e-15)
