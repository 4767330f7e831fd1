"""The capture assistant: its poor-condition indicators on hand-made images, its matcher, and
the whole of `harness capture` on a rendered video of one revolution with blurred and dark frames."""

import json
import math
import sys
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest

from harness.assistant.indicators import (
    BLUR_FRACTION,
    DOF_LIMIT,
    UNEVEN_LIMIT,
    Matcher,
    blur_score,
    clipped_fractions,
    geometric_inliers,
    illumination_unevenness,
    sharp_fraction,
    subject_tiles,
)
from harness.assistant.session import DEFAULT_THRESHOLD
from harness.cli import main

ROOT = Path(__file__).resolve().parents[2]


def speckle(shape=(240, 320), seed=0, sigma=2.0):
    rng = np.random.default_rng(seed)
    field = cv2.GaussianBlur(rng.standard_normal(shape).astype(np.float32), (0, 0), sigma)
    return np.clip(128 + 60 * field / field.std(), 0, 255).astype(np.uint8)


# --------------------------------------------------------------------------------------------
# Indicators


def test_clipped_fractions_on_hand_counts():
    gray = np.full((10, 10), 128, np.uint8)
    gray.flat[:3] = 255
    gray.flat[3:8] = 0
    gray.flat[8] = 250  # the white clip level counts; 249 would not
    gray.flat[9] = 5
    assert clipped_fractions(gray) == (pytest.approx(0.04), pytest.approx(0.06))


def test_blur_score_drops_under_motion_blur():
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from capture_assistant import motion_blur

    sharp = speckle()
    assert blur_score(motion_blur(sharp, 11)) < BLUR_FRACTION * blur_score(sharp)
    assert blur_score(np.full((50, 50), 90, np.uint8)) == 0.0
    assert blur_score((sharp * 0.35).astype(np.uint8)) == pytest.approx(blur_score(sharp), rel=0.1)  # not exposure


def test_subject_tiles_skip_the_plain_backdrop():
    gray = np.full((240, 320), 200, np.uint8)
    gray[60:180, 80:240] = speckle((120, 160))
    sel = subject_tiles(gray).reshape(8, 8)
    assert sel[2:6, 2:6].all() and not sel[0].any() and not sel[:, 0].any()


def test_illumination_unevenness_sees_a_light_falloff_and_not_an_even_light():
    gray = speckle()
    assert illumination_unevenness(gray) < 0.4  # the speckle's own tile-to-tile spread
    ramp = np.linspace(0.15, 1.0, gray.shape[1])[None, :]  # lit from one side
    uneven = (gray * ramp).astype(np.uint8)
    assert illumination_unevenness(uneven) > UNEVEN_LIMIT
    assert math.isnan(illumination_unevenness(np.full((80, 80), 50, np.uint8)))


def test_sharp_fraction_sees_half_the_subject_out_of_focus():
    gray = speckle()
    assert sharp_fraction(gray) > 0.9
    half = gray.copy()
    half[:, 160:] = cv2.GaussianBlur(gray, (0, 0), 3.0)[:, 160:]
    assert 0.3 < sharp_fraction(half) <= DOF_LIMIT + 0.1
    defocused = cv2.GaussianBlur(gray, (0, 0), 3.0)
    assert sharp_fraction(defocused) > 0.9  # evenly soft is not a depth-of-field problem; blur_score sees it


def test_the_matcher_finds_a_shifted_view_and_not_another_pattern():
    m = Matcher()
    a = speckle(seed=1)
    shifted = np.roll(a, (7, 11), axis=(0, 1))
    fa, fs, fo = m.features(a), m.features(shifted), m.features(speckle(seed=2))
    same = m.match(fa, fs)
    assert len(same) > 100 and len(m.match(fa, fo)) < 0.1 * len(same)
    d = fs[0][same[:, 1]] - fa[0][same[:, 0]]
    assert np.median(d, axis=0) == pytest.approx([11, 7], abs=0.5)
    assert geometric_inliers(fa, fs, same) > 0.8 * len(same)


def test_the_default_threshold_is_the_papers_band_middle():
    assert DEFAULT_THRESHOLD == 0.4


# --------------------------------------------------------------------------------------------
# The whole assistant on a rendered revolution


STEP = 2.0
BLURRED = {30, 31}
DARK = set(range(100, 108))


@pytest.fixture(scope="module")
def video(tmp_path_factory):
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from capture_assistant import make_video

    root = tmp_path_factory.mktemp("assistant")
    made = make_video(root / "turn.avi", root / "cache", (320, 240), STEP, extra_deg=60, blurred=BLURRED, dark=DARK)
    return root, made


@pytest.fixture(scope="module")
def captured(video):
    root, made = video
    out = root / "out"
    # 0.5: the top of the paper's band, where the advisor's overlap check says the app prompts.
    assert main(["capture", str(root / "turn.avi"), "--out", str(out), "--degrees-per-frame", str(STEP),
                 "--threshold", "0.5"]) == 0
    return out, made, json.loads((out / "capture.json").read_text()), pd.read_csv(out / "capture.csv")


def test_it_keeps_frames_at_a_steady_step_and_stops_after_one_revolution(captured):
    out, made, summary, table = captured
    assert summary["revolution_complete"], summary["stopped"]
    per_rev = made["views_per_revolution"]
    last = table["frame"].max()
    assert per_rev * 0.85 <= last <= per_rev + 25  # it saw the turn end and did not run on
    kept = table[table["kept"]]
    gaps = np.diff(kept["frame"].to_numpy())
    assert len(kept) >= 8 and gaps.min() >= 2
    assert summary["implied_angle_step_deg"] == pytest.approx(np.median(gaps) * STEP)
    assert len(list((out / "keyframes").glob("key_*.png"))) == len(kept)
    assert (out / "contact_sheet.png").stat().st_size > 1000


def test_it_never_keeps_a_blurred_frame_and_flags_exactly_the_bad_ones(captured):
    out, _, summary, table = captured
    kept = set(table.loc[table["kept"], "frame"])
    assert not kept & (BLURRED | DARK)
    flagged_blur = set(table.loc[table["blurred"], "frame"])
    flagged_dark = set(table.loc[table["under_exposed"], "frame"])
    assert flagged_blur == BLURRED
    assert flagged_dark == DARK
    clean = table[~table["frame"].isin(BLURRED | DARK)]
    assert not clean[["blurred", "over_exposed", "under_exposed", "uneven_light", "shallow_focus"]].any().any()
    assert any("frame 30: blurred" == w for w in summary["warnings"])
    log = (out / "capture.log").read_text()
    assert "frame 30: warning: blurred" in log and "frame 100: warning: under exposed" in log
    assert log.count(": keyframe ") == len(kept) and "stopped: revolution complete" in log


def test_the_first_photo_is_taken_where_the_advisors_overlap_check_prompts(captured, tmp_path):
    """The same rule offline: `harness advise` matches view 0 with views 1..K and prompts where
    the count falls to 50 % of pair (0, 1)'s; the assistant takes its second photo there too."""
    from harness.analysis.advise import overlap_check
    from harness.options import ReconstructionOptions

    _, made, summary, _ = captured
    views = sorted((Path(made["render_folder"]) / "images").glob("view_*.png"))[:21]
    check = overlap_check(views, (), ReconstructionOptions(), tmp_path, 0, STEP)
    second = summary["kept"][1]["frame"]
    assert abs(second * STEP - check.prompt_k * STEP) <= 2 * STEP, (second, check.prompt_k)


def test_the_advisor_ran_on_the_first_pair(captured):
    out, _, summary, _ = captured
    assert summary["advice"]["pick"].startswith("clahe(")
    assert summary["advice"]["on_keyframes"][0].startswith("key_000")
    assert (out / "advice" / "advice.csv").exists()
    assert summary["threshold"] == 0.5 and summary["threshold_source"] == "--threshold"


def test_every_kept_view_reconstructs(captured, tmp_path):
    from harness.options import ReconstructionOptions
    from harness.pipeline.reconstruct import main as reconstruct

    out, _, summary, _ = captured
    result = reconstruct(out / "keyframes", tmp_path / "rec", ReconstructionOptions(), seed=0)
    import pycolmap

    rec = pycolmap.Reconstruction(str(result.model_dir))
    assert rec.num_reg_images() == summary["keyframes"]


def test_a_folder_of_frames_is_the_same_code_path(video, tmp_path):
    root, made = video
    frames = tmp_path / "frames"
    frames.mkdir()
    cap = cv2.VideoCapture(str(root / "turn.avi"))
    i = 0
    while i < 60:
        ok, image = cap.read()
        if not ok:
            break
        cv2.imwrite(str(frames / f"f{i:04d}.png"), image)
        i += 1
    out = tmp_path / "out"
    assert main(["capture", str(frames), "--out", str(out), "--max-frames", "50", "--apply"]) == 0
    table = pd.read_csv(out / "capture.csv")
    assert len(table) == 50 and table["kept"].sum() >= 2
    summary = json.loads((out / "capture.json").read_text())
    assert summary["source"]["kind"] == "folder" and summary["threshold"] == DEFAULT_THRESHOLD
    assert summary["threshold_source"].startswith("the middle of the paper's 30-50 % band")
    assert summary["stopped"] == "--max-frames 50 reached"
    assert summary["degrees_per_frame"] is None and summary["implied_angle_step_deg"] is None
    kept = sorted(p.name for p in (out / "keyframes").glob("key_*.png"))
    assert sorted(p.name for p in (out / "keyframes_preprocessed").glob("key_*.png")) == kept  # --apply
    assert summary["advice"]["pick"] is not None


def test_a_coarse_folder_is_warned_of_and_capture_and_advise_agree_on_its_first_pair(video, tmp_path, capsys):
    """Every 8th frame of the 2-degree turn: 16 degrees between frames, so each step overshoots the
    threshold (trigger ratios far under it) and the keyframes are farther apart than any step that
    registered every view in the shipped angle study; both are said with their numbers. The
    advisor on the capture's first pair picks what `harness advise KEYFRAMES --first 2` picks."""
    root, _ = video
    frames = tmp_path / "coarse"
    frames.mkdir()
    cap = cv2.VideoCapture(str(root / "turn.avi"))
    for i in range(96):
        ok, image = cap.read()
        if ok and i % 8 == 0 and not (set(range(i, i + 1)) & (BLURRED | DARK)):
            cv2.imwrite(str(frames / f"f{i:04d}.png"), image)
    out = tmp_path / "out"
    assert main(["capture", str(frames), "--out", str(out), "--degrees-per-frame", str(8 * STEP)]) == 0
    printed = capsys.readouterr().out
    summary = json.loads((out / "capture.json").read_text())
    ratios = summary["trigger_ratios"]
    assert ratios and float(np.median(ratios)) < 0.5 * summary["threshold"]
    coarse, large = summary["capture_warnings"]
    assert f"against a threshold of {summary['threshold']:.2f}" in coarse and f"{min(ratios):.2f}" in coarse
    assert f"{summary['implied_angle_step_deg']:.1f} degrees, is larger than 15 degrees" in large
    assert printed.count("WARNING: ") == 2
    pick = summary["advice"]["pick"]
    assert main(["advise", str(out / "keyframes"), "--first", "2", "--overlap-views", "0",
                 "--out", str(tmp_path / "advice")]) == 0
    assert json.loads((tmp_path / "advice" / "advice.json").read_text())["pick"] == pick
    assert summary["advice"]["same_as"].endswith("--first 2 --overlap-views 0")


@pytest.mark.parametrize("args, fragment", [
    (["nowhere.avi"], "not a camera index, a video file or a folder of frames"),
    (["{tmp}", "--threshold", "1.5"], "--threshold 1.5: expected a fraction in (0, 1)"),
    (["{tmp}/notes.txt"], "cannot be opened as a video"),
    (["{tmp}/broken"], "f0001.png: not an image"),
    (["{tmp}/frames", "--serve", "70000"], "--serve 70000: expected a port"),
    (["{tmp}/frames", "--rpm", "2"], "--rpm 2: the source has no frame rate; give --fps as well"),
])
def test_bad_sources_and_thresholds_are_exit_2(tmp_path, capsys, args, fragment):
    (tmp_path / "notes.txt").write_text("not a video")
    (tmp_path / "frames").mkdir()
    cv2.imwrite(str(tmp_path / "frames" / "f0001.png"), np.full((24, 32, 3), 90, np.uint8))
    (tmp_path / "broken").mkdir()
    (tmp_path / "broken" / "f0001.png").write_bytes(b"\x89PNG\r\n\x1a\n truncated")
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    assert main(["capture", *args, "--out", str(tmp_path / "o")]) == 2
    assert fragment in capsys.readouterr().err
    assert not (tmp_path / "o").exists()  # refused before --out is made


# --------------------------------------------------------------------------------------------
# The live page


def test_the_live_page_renders_in_headless_chromium(video, tmp_path, capsys):
    import shutil
    import subprocess
    import urllib.error
    import urllib.request

    from harness.assistant.liveview import LiveView
    from harness.assistant.session import Assistant, Frame

    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        pytest.skip("no chromium (scripts/setup installs Debian's as root)")
    root, _ = video
    assistant, view = Assistant(threshold=0.5), LiveView(0, 0.5).start()
    try:
        assert view.server.server_address[0] == "127.0.0.1"
        cap = cv2.VideoCapture(str(root / "turn.avi"))
        review = {"degrees_per_frame": STEP, "implied_step_deg": 24.0, "advice_pick": "clahe(clip_limit=2.0, tile_grid=8)",
                  "advice_verdict": "no clear winner", "capture_warnings": ["the implied step between keyframes, 24.0 degrees"]}
        for i in range(40):
            ok, image = cap.read()
            assistant.feed(Frame(i, i / 10, image))
            view.update(assistant, assistant.last_live, assistant.last_matched, review)
        kept = len(assistant.keyframes)
        with pytest.raises(urllib.error.HTTPError, match="404"):
            urllib.request.urlopen(view.url + "../etc/passwd")
        state = json.loads(urllib.request.urlopen(view.url + "state.json").read())
        assert state["frames"] == 40 and len(state["kept"]) == kept and len(state["trace"]) == 40
        shot = tmp_path / "live-page.png"
        common = [chromium, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                  "--window-size=1100,1000", "--virtual-time-budget=5000"]
        subprocess.run(common + [f"--screenshot={shot}", view.url], capture_output=True, timeout=120, check=True)
        dom = subprocess.run(common + ["--dump-dom", view.url], capture_output=True, text=True, timeout=120,
                             check=True).stdout
    finally:
        view.close()
    assert "frames seen <b>40</b>" in dom and f"kept <b>{kept}</b>" in dom
    assert dom.count('src="key/') == kept and "<polyline" in dom and "frame 30: blurred" in dom
    # The trace explains itself: axes with ticks in frames and degrees, the threshold and keyframes named.
    assert ">match ratio<" in dom and ">frame (degrees turned)<" in dom and ">10 (20°)<" in dom
    assert "threshold 0.50: a photograph is taken at or below it" in dom and ">k1<" in dom
    assert "implied step between keyframes <b>24.0°</b>" in dom
    assert "advisor's pick <b>clahe(clip_limit=2.0, tile_grid=8) (no clear winner)</b>" in dom
    assert "<div>the implied step between keyframes, 24.0 degrees</div>" in dom and 'class="none"' not in dom
    page = cv2.imread(str(shot))
    assert page is not None and page.shape[:2] == (1000, 1100) and page.std() > 20  # more than a blank page
    quiet = LiveView(0, 0.5).start()  # nothing seen yet: the page says there is nothing to warn of
    try:
        dom = subprocess.run(common + ["--dump-dom", quiet.url], capture_output=True, text=True, timeout=120,
                             check=True).stdout
    finally:
        quiet.close()
    assert '<div class="none">no warnings</div>' in dom and "after the first two keyframes" in dom
    with capsys.disabled():
        print(f"\n  live page screenshot: {shot}")


def test_capture_serves_the_page_while_it_runs(video, tmp_path, capsys):
    root, _ = video
    assert main(["capture", str(root / "turn.avi"), "--out", str(tmp_path / "o"), "--max-frames", "15",
                 "--serve", "0", "--linger", "0", "--rpm", str(STEP * 10 / 6)]) == 0  # 10 frames/s
    assert "live page at http://127.0.0.1:" in capsys.readouterr().err
    summary = json.loads((tmp_path / "o" / "capture.json").read_text())
    assert summary["degrees_per_frame"] == pytest.approx(STEP) and summary["source"]["fps"] == pytest.approx(10)


@pytest.mark.parametrize("flag, value, fragment", [
    ("--fps", "0", "--fps 0: expected a number > 0"),
    ("--degrees-per-frame", "-2", "--degrees-per-frame -2: expected a number > 0"),
    ("--rpm", "nan", "--rpm nan: expected a number > 0"),
    ("--linger", "-1", "--linger -1: expected seconds >= 0"),
    ("--candidates", "{tmp}/nowhere.yaml", "nowhere.yaml: cannot read"),
])
def test_bad_numbers_and_candidates_are_refused_before_anything_is_written(tmp_path, capsys, flag, value, fragment):
    frames = tmp_path / "frames"
    frames.mkdir()
    cv2.imwrite(str(frames / "f0000.png"), np.zeros((32, 32, 3), np.uint8))
    out = tmp_path / "o"
    assert main(["capture", str(frames), "--out", str(out), flag, value.replace("{tmp}", str(tmp_path))]) == 2
    assert fragment in capsys.readouterr().err
    assert not out.exists()
