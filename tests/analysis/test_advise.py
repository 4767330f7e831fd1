"""The advisor on a bare folder of images with no ground truth (rendered views copied out)."""

import json
import shutil
import textwrap

import pandas as pd
import pytest

from harness.analysis.advise import candidates, list_images, prompt_and_safe
from harness.cli import main
from harness.sweep.parser import load_sweep

SETTINGS = textwrap.dedent("""
    name: settings
    scene: {type: cuboid}
    preprocess:
      - {op: clahe, clip_limit: [0, 2, 4]}
""")


@pytest.fixture
def bare_folder(tiny_render, tmp_path):
    photos = tmp_path / "photos"
    photos.mkdir()
    for i, src in enumerate(sorted((tiny_render.path / "images").glob("*.png"))[:6]):
        shutil.copy(src, photos / f"IMG_{i:04d}.PNG")  # a camera's names, upper-case suffix
    (photos / "notes.txt").write_text("not an image")
    settings = tmp_path / "settings.yaml"
    settings.write_text(SETTINGS)
    return photos, settings


def test_candidates_follow_the_sweep_order(tmp_path):
    settings = tmp_path / "settings.yaml"
    settings.write_text(SETTINGS)
    c = candidates(load_sweep(settings))
    assert [x.value for x in c] == [0.0, 2.0, 4.0]
    assert c[0].label == "clahe(clip_limit=0.0, tile_grid=8)"


def test_advise_on_plain_images(bare_folder, tmp_path, capsys):
    photos, settings = bare_folder
    assert len(list_images(photos)) == 6
    out = tmp_path / "advice"
    assert main(["advise", str(settings), "--images", str(photos), "--angle-step", "30",
                 "--overlap-views", "3", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "recommended:" in printed
    table = pd.read_csv(out / "advice.csv")
    assert list(table["value"]) == [0.0, 2.0, 4.0]
    assert (table["features"] > 50).all()
    assert (table["putative"] >= table["inliers"]).all() and (table["inliers"] > 0).all()
    # CLAHE raises local contrast, so SIFT finds more keypoints as the clip limit rises.
    assert table["features"].iloc[2] > table["features"].iloc[0]
    advice = json.loads((out / "advice.json").read_text())
    assert advice["pick"] in set(table["setting"])
    assert advice["n_first"] == 3
    ov = pd.read_csv(out / "overlap.csv")
    assert list(ov["k"]) == [1, 2, 3] and list(ov["angle_deg"]) == [30, 60, 90]
    assert ov["ratio"].iloc[0] == 1.0
    assert ov["ratio"].iloc[-1] < ov["ratio"].iloc[0]  # 90 degrees apart shares less
    # The prompt and the safe step are the rule's on the ratios measured (the rule itself is
    # tested on hand-worked ratios below), and the prompt is said so.
    k = advice["overlap"]["prompt_k"]
    assert (k, advice["overlap"]["last_safe_k"]) == prompt_and_safe(list(zip(ov["k"], ov["ratio"])))
    if k is None:
        assert "a larger step is likely safe" in printed and "capture app" not in printed
    else:
        assert f"the capture app would have prompted for the next photo at {k} x input step" in printed
    assert (out / "advice.png").stat().st_size > 1000 and (out / "advice.pdf").exists()
    assert not (out / "work").exists()  # scratch images are removed


def test_advise_on_an_empty_folder_is_a_clear_error(bare_folder, tmp_path, capsys):
    _, settings = bare_folder
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["advise", str(settings), "--images", str(empty)]) == 2
    assert "no images" in capsys.readouterr().err


def _advice(ratios, consecutive_ok=True):
    from harness.analysis.advise import Advice, Candidate, Overlap

    table = pd.DataFrame([{"setting": "none", "value": 0.0, "features": 1000.0, "putative": 400.0,
                           "inliers": 380.0, "pct_matched": 40.0, "pct_inliers": 95.0, "inlier_peak": True}])
    ov = pd.DataFrame({"k": range(1, len(ratios) + 1), "ratio": ratios})
    prompt, safe = prompt_and_safe(list(zip(ov["k"], ratios)))
    pick = Candidate("none", 0.0, ())
    return Advice(table, pick, pick, Overlap(ov, prompt, safe, consecutive_ok), 3, 1.0)


def test_format_advice_says_where_the_app_would_prompt():
    from harness.analysis.advise import format_advice

    text = format_advice(_advice([1.0, 0.62, 0.41, 0.22]), angle_step=15)
    assert "k=1 100%, k=2 62%, k=3 41%, k=4 22%" in text
    assert "prompted for the next photo at 3 x input step = 45 deg" in text
    assert "largest step with matches >= 30 % of the reference: 3 x input step = 45 deg" in text
    assert "consecutive views overlap enough" in text
    assert next(ln for ln in text.splitlines() if ln.startswith("none ")).endswith(" <- recommended")


def test_format_advice_with_no_prompt_and_too_little_overlap():
    from harness.analysis.advise import format_advice

    text = format_advice(_advice([1.0, 0.9, 0.8], consecutive_ok=False))
    assert "matches stayed above 50 % up to 3 x input step: a larger step is likely safe" in text
    assert "WARNING: consecutive views overlap too little" in text
    assert "prompted" not in text


def test_the_advisor_gives_the_same_advice_on_every_run_with_every_core(bare_folder, tmp_path, monkeypatch):
    """Matching runs on one thread whatever --threads (concurrent matching is not promised to
    reproduce): repeated runs with all cores give the same table, byte for byte."""
    import os

    photos, settings = bare_folder
    monkeypatch.setattr(os, "cpu_count", lambda: 4)  # more threads than this machine has cores
    tables = []
    for k in range(3):
        out = tmp_path / f"advice{k}"
        assert main(["advise", str(settings), "--images", str(photos), "--angle-step", "30",
                     "--overlap-views", "3", "--out", str(out)]) == 0
        table = pd.read_csv(out / "advice.csv").drop(columns=["seconds"])
        tables.append((table, pd.read_csv(out / "overlap.csv"), json.loads((out / "advice.json").read_text())["pick"]))
    for table, overlap, pick in tables[1:]:
        pd.testing.assert_frame_equal(table, tables[0][0], check_exact=True)
        pd.testing.assert_frame_equal(overlap, tables[0][1], check_exact=True)
        assert pick == tables[0][2]


def test_the_capture_apps_rule_on_hand_worked_ratios():
    """Band 30-50 %: the prompt is the first ratio at or below 0.50, the safe step the last of
    the leading run at or above 0.30."""
    assert prompt_and_safe([(1, 1.0), (2, 0.72), (3, 0.50), (4, 0.31), (5, 0.29), (6, 0.40)]) == (3, 4)
    assert prompt_and_safe([(1, 1.0), (2, 0.9), (3, 0.8)]) == (None, 3)  # never prompts: all safe
    assert prompt_and_safe([(1, 1.0), (2, 0.2)]) == (2, 1)
    assert prompt_and_safe([(1, float("nan")), (2, 0.4)]) == (2, None)  # no reference pair: nothing safe
    assert prompt_and_safe([]) == (None, None)
    assert prompt_and_safe([(1, 0.45), (2, 0.35)], band=(0.4, 0.6)) == (1, 1)


def test_winner_hand_worked():
    from harness.analysis.advise import pair_pct_inliers, winner

    assert pair_pct_inliers([(0, 1, 200, 180), (1, 2, 100, 80), (2, 3, 0, 0)])[:2] == [90.0, 80.0]
    # Pick 0: pairs 90 and 80 (mean 85, range 10); runner-up 1: 84 and 82 (mean 83, range 2).
    # The lead, 2 points, is within the larger range, 10: no clear winner.
    v = winner([[90.0, 80.0], [84.0, 82.0], [70.0, 71.0]], 0)
    assert (v.runner_up, v.margin_pp, v.spread_pp, v.clear) == (1, 2.0, 10.0, False)
    # Pick 2 leads 1 by 10 with ranges 1 and 2: a clear winner.
    v = winner([[60.0, 61.0], [84.0, 82.0], [94.0, 93.0]], 2)
    assert (v.runner_up, v.margin_pp, v.spread_pp, v.clear) == (1, 10.5, 2.0, True)
    assert winner([[90.0], [80.0]], 0).clear is None  # one pair: no spread to judge by
    assert winner([[90.0, 91.0]], 0).runner_up is None and winner([[1.0]], None) is None


def _textured_views(folder, n=3, shift=6):
    import cv2
    import numpy as np

    rng = np.random.default_rng(3)
    big = cv2.GaussianBlur(rng.standard_normal((300, 420)).astype(np.float32), (0, 0), 2.0)
    big = 128 + 60 * big / big.std()
    folder.mkdir()
    for k in range(n):  # turned, moved and noisy views: not every match survives verification
        m = cv2.getRotationMatrix2D((210, 150), 4.0 * k, 1.0 - 0.03 * k)
        m[0, 2] += k * shift
        view = cv2.warpAffine(big, m, (420, 300))[30:270, 50:370] + rng.normal(0, 25, (240, 320))
        cv2.imwrite(str(folder / f"IMG_{k:04d}.png"), np.clip(view, 0, 255).astype(np.uint8))
    return folder


def test_two_settings_that_tie_give_no_clear_winner(tmp_path):
    """Two candidates with the same effect (CLAHE off, and an identity resize) measure the same on
    every pair: the advisor says it cannot separate them, with the spread it judged by."""
    from harness.analysis.advise import Candidate, advise, format_advice
    from harness.options import PreprocessStep, ReconstructionOptions

    images = sorted(_textured_views(tmp_path / "photos", n=4).iterdir())
    same = (PreprocessStep("resize", (("factor", 1.0),)),)
    cands = [Candidate("identity", 0, ()), Candidate("resize 1.0", 1, same),
             Candidate("blur", 2, (PreprocessStep("convolution", (("kernel", -9),)),))]
    a = advise(images, cands, ReconstructionOptions(), tmp_path / "advice", n_first=4, overlap_views=0, threads=1)
    t = a.table
    tied = ["features", "putative", "inliers", "pct_inliers", "pct_inliers_pairs"]
    assert t.loc[0, tied].tolist() == t.loc[1, tied].tolist()  # the tie is exact, pair by pair
    assert a.pick is not None and a.verdict.clear is False
    assert abs(a.verdict.margin_pp) <= a.verdict.spread_pp
    text = format_advice(a)
    assert "pairs range" in text and "no clear winner" in text and "3 pairs" in text
    data = json.loads((tmp_path / "advice" / "advice.json").read_text())
    assert data["verdict"]["text"] in text and {"pct_inliers_low", "pct_inliers_high"} <= set(t.columns)
