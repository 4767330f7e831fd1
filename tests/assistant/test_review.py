"""The capture's own warnings on hand-worked numbers, and the largest registered step kept equal
to the shipped angle study's table."""

from pathlib import Path

import pandas as pd

from harness.assistant.review import (
    ANGLE_STUDY,
    LARGEST_REGISTERED_STEP_DEG,
    capture_warnings,
    implied_step,
    trigger_ratios,
)

ROOT = Path(__file__).resolve().parents[2]


def test_trigger_ratios_and_the_implied_step():
    kept = [{"frame": 0, "ratio": float("nan")}, {"frame": 5, "ratio": 0.2}, {"frame": 10, "ratio": 0.3},
            {"frame": 20, "ratio": 0.1}]
    assert trigger_ratios(kept) == [0.2, 0.3, 0.1]
    assert implied_step(kept, 7.5) == 37.5  # median gap 5 frames x 7.5 degrees
    assert implied_step(kept, None) is None and implied_step(kept[:1], 2.0) is None


def test_a_coarse_input_and_a_large_step_are_named_with_their_numbers():
    # The folder: ratios 0.07-0.34 against 0.4, keyframes 37.5 degrees apart.
    warnings = capture_warnings([0.07, 0.2, 0.34, 0.1], 0.4, 37.5)
    assert len(warnings) == 2
    assert "match ratios 0.07-0.34 (median 0.15) against a threshold of 0.40" in warnings[0]
    assert "37.5 degrees, is larger than 15 degrees" in warnings[1] and ANGLE_STUDY in warnings[1]
    # At the threshold, and a small step: nothing to say.
    assert capture_warnings([0.38, 0.39, 0.4], 0.4, 6.0) == []
    assert capture_warnings([0.1], 0.4, None) == []  # one trigger is no pattern


def test_the_largest_registered_step_is_the_angle_studys():
    t = pd.read_csv(ROOT / ANGLE_STUDY / "results.csv")
    every = t.groupby("capture_angle_step").apply(
        lambda g: bool(((g["status"] == "ok") & (g["registered"] == g["n_views"])).all()), include_groups=False)
    assert every[every].index.max() == LARGEST_REGISTERED_STEP_DEG
    assert not every[every.index > LARGEST_REGISTERED_STEP_DEG].any()
