"""Independent trials (harness.sweep.trials, issue 32): what a seed draws, within its bounds,
each factor from its own generator; a sweep without trials: keeps its cells to the bit."""

import math

import numpy as np
import pytest

from harness.errors import ConfigError
from harness.options import config_hash
from harness.sweep.parser import parse_sweep
from harness.sweep.trials import FACTORS, TrialSpec, draw, parse_trials

DOC = {"name": "t", "rig": "paper", "scene": "scenes/cuboid-paper.yaml", "capture": {"resolution": [96, 72]},
       "seeds": [0, 1, 2], "preprocess": [{"op": "clahe", "clip_limit": [1.0, 2.0]}]}
ALL = {"vary": list(FACTORS)}


def test_without_trials_a_sweep_keeps_its_cells_and_keys():
    plain = parse_sweep(DOC)
    same = parse_sweep({**DOC, "trials": {"vary": ["sensor"]}})  # the documented default, spelled out
    assert [config_hash(c.config) for c in plain.cells] == [config_hash(c.config) for c in same.cells]
    assert all(c.config.trials == () and c.config.capture.placement_mm == (0.0, 0.0) for c in plain.cells)


def test_each_seed_draws_its_trial_and_every_setting_of_it_shares_the_draw():
    sweep = parse_sweep({**DOC, "trials": ALL})
    by_seed = {}
    for cell in sweep.cells:
        c = cell.config
        key = (c.capture.placement_mm, c.capture.yaw_deg, c.capture.start_angle_deg, c.capture.lamp,
               c.capture.softboxes, c.capture.softbox_balance, c.scene.texture_seed, c.capture.sensor_seed)
        by_seed.setdefault(c.seed, set()).add(key)
    assert all(len(v) == 1 for v in by_seed.values())  # both clip limits of a seed: one trial (paired blocks)
    assert len({next(iter(v)) for v in by_seed.values()}) == 3  # three seeds, three trials
    assert all(cell.config.trials == FACTORS for cell in sweep.cells)


def test_the_draws_stay_within_their_bounds():
    spec = TrialSpec(FACTORS, placement_mm=2.0, yaw_deg=30.0, start_angle_deg=4.5, lights=0.2)
    xs = []
    for seed in range(300):
        capture, scene = draw(spec, seed, lamp=0.35, softboxes=0.6)
        x, y = capture["placement_mm"]
        assert math.hypot(x, y) <= 2.0 + 1e-3 and abs(capture["yaw_deg"]) <= 30.0
        assert 0.0 <= capture["start_angle_deg"] < 4.5 + 1e-9
        assert 0.35 * 0.8 - 1e-4 <= capture["lamp"] <= 0.35 * 1.2 + 1e-4
        assert 0.6 * 0.8 - 1e-4 <= capture["softboxes"] <= 0.6 * 1.2 + 1e-4
        assert abs(capture["softbox_balance"]) <= 0.2 and 0 <= scene["texture_seed"] < 2**31 - 1
        assert "sensor_seed" not in capture  # the sensor varies: the cell's seed draws it
        xs.append((x, y))
    xs = np.array(xs)
    # uniform over the disc: about a quarter of the draws within half the radius
    assert 0.18 < np.mean(np.hypot(*xs.T) < 1.0) < 0.32
    assert abs(xs.mean(axis=0)).max() < 0.2


def test_a_factor_added_to_vary_leaves_the_others_draws_alone():
    one, _ = draw(TrialSpec(("placement",)), 7, 0.35, 0.6)
    both, _ = draw(TrialSpec(("placement", "lights", "start_angle")), 7, 0.35, 0.6)
    assert one["placement_mm"] == both["placement_mm"] and one["yaw_deg"] == both["yaw_deg"]
    assert one["sensor_seed"] == both["sensor_seed"] == 0  # without sensor in vary, seed 0's noise on every trial


def test_malformed_trials_are_refused_with_their_key_path():
    problems = []
    parse_trials({"vary": ["placment", "sensor", "sensor"], "lights": 2, "yaw": 3}, lambda path, msg: problems.append((path, msg)))
    paths = [p for p, _ in problems]
    assert paths.count("trials.vary") == 2 and "trials.lights" in paths and "trials" in paths
    with pytest.raises(ConfigError, match="trials.start_angle_deg"):
        parse_sweep({**DOC, "trials": {"start_angle_deg": -1}})
    with pytest.raises(ConfigError, match="photographs were taken once"):
        parse_sweep({"name": "p", "scene": {"type": "photos", "images": "scenes/photos/dinoSparseRing"},
                     "trials": {"vary": ["placement"]}})
