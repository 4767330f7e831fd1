"""Independent trials: what a seed decides besides the sensor (issue 32).

By default a seed draws the sensor's noise and drifts and RANSAC's choices, and every seed of a
rendered sweep shares one render set: the scatter between seeds is then what a lab would see
photographing the same set-up again without touching it. A lab's repeated trials differ in more:
where the specimen sits on the turntable and how it is turned, the angle the capture starts at,
the lights, the print. A sweep's ``trials:`` section names what each seed draws::

    trials:
      vary: [placement, start_angle, lights, texture, sensor]   # default: [sensor]
      placement_mm: 3.0      # the subject's centre within this radius of the turntable axis
      yaw_deg: 180.0         # and turned by up to this either way
      start_angle_deg: 9.0   # the first view anywhere in [0, this)
      lights: 0.1            # lamp and soft boxes each within +-10 % of their level, the boxes
                             # unbalanced by up to +-10 % (left against right)

Each factor is drawn from its own generator, seeded by (the seed, the factor), so adding a
factor to ``vary`` never changes another's draw, and every setting of one seed shares the
seed's trial: its renders are made once and the trials stay paired blocks for the tests of
harness.analysis.resolve. A draw becomes plain option values (:func:`apply`): the capture's
``placement_mm``, ``yaw_deg``, ``start_angle_deg``, ``lamp``, ``softboxes``, ``softbox_balance``
and ``sensor_seed``, the subject's ``texture_seed``; so the render and capture keys, the ground
truth and the results table follow from the options as everywhere else. Without ``sensor`` in
``vary`` the sensor draws from seed 0 on every trial (RANSAC still follows the seed).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

FACTORS = ("placement", "start_angle", "lights", "texture", "sensor")
DEFAULT_VARY = ("sensor",)
#: Mixed into every factor's generator, so a trial's draws are not the seed's other streams.
SALT = 32_032


@dataclass(frozen=True)
class TrialSpec:
    """What each seed draws, and within which bounds."""

    vary: tuple[str, ...] = DEFAULT_VARY
    placement_mm: float = 3.0
    yaw_deg: float = 180.0
    start_angle_deg: float = 9.0
    lights: float = 0.1

    @property
    def default(self) -> bool:
        return self == TrialSpec()


#: Each bound's accepted range (inclusive).
BOUNDS = {"placement_mm": (0.0, 20.0), "yaw_deg": (0.0, 180.0), "start_angle_deg": (0.0, 360.0), "lights": (0.0, 0.5)}


def parse_trials(raw: Any, problem) -> TrialSpec:
    """``trials:`` of a sweep file; ``problem(path, message)`` reports what is wrong."""
    if raw is None:
        return TrialSpec()
    if not isinstance(raw, dict):
        problem("trials", f"expected a mapping (vary: [...] and bounds), not {type(raw).__name__}")
        return TrialSpec()
    unknown = sorted(set(raw) - {"vary", *BOUNDS})
    if unknown:
        problem("trials", f"unknown key{'s' if len(unknown) > 1 else ''} {', '.join(unknown)}; expected vary, "
                          + ", ".join(BOUNDS))
    vary = raw.get("vary", list(DEFAULT_VARY))
    if not isinstance(vary, list) or not all(isinstance(v, str) for v in vary):
        problem("trials.vary", f"expected a list of factors ({', '.join(FACTORS)})")
        vary = list(DEFAULT_VARY)
    bad = [v for v in vary if v not in FACTORS]
    if bad:
        problem("trials.vary", f"unknown factor{'s' if len(bad) > 1 else ''} {', '.join(bad)}; expected some of "
                               f"{', '.join(FACTORS)}")
    if len(set(vary)) != len(vary):
        problem("trials.vary", "names a factor twice")
    bounds = {}
    for key, (lo, hi) in BOUNDS.items():
        if key not in raw:
            continue
        value = raw[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not (lo <= value <= hi) \
                or not math.isfinite(value):
            problem(f"trials.{key}", f"{value!r} is not accepted; expected a number in [{lo:g}, {hi:g}]")
            continue
        bounds[key] = float(value)
    return TrialSpec(tuple(v for v in FACTORS if v in vary), **bounds)


def _rng(seed: int, factor: str) -> np.random.Generator:
    return np.random.default_rng([SALT, seed, FACTORS.index(factor)])


def draw(spec: TrialSpec, seed: int, lamp: float, softboxes: float) -> tuple[dict, dict]:
    """The trial of ``seed``: (capture option values, subject option values) it sets. ``lamp``
    and ``softboxes``: the rig's levels the lights factor scales."""
    capture: dict = {}
    scene: dict = {}
    if "placement" in spec.vary:
        g = _rng(seed, "placement")
        r, phi = spec.placement_mm * math.sqrt(g.random()), 2 * math.pi * g.random()
        capture["placement_mm"] = (round(r * math.cos(phi), 3), round(r * math.sin(phi), 3))
        capture["yaw_deg"] = round(spec.yaw_deg * (2 * g.random() - 1), 2)
    if "start_angle" in spec.vary:
        capture["start_angle_deg"] = round(spec.start_angle_deg * _rng(seed, "start_angle").random(), 3)
    if "lights" in spec.vary:
        g = _rng(seed, "lights")
        u = g.uniform(-spec.lights, spec.lights, 3)
        capture["lamp"] = round(lamp * (1 + u[0]), 4)
        capture["softboxes"] = round(softboxes * (1 + u[1]), 4)
        if softboxes > 0:
            capture["softbox_balance"] = round(float(u[2]), 4)
    if "texture" in spec.vary:
        scene["texture_seed"] = int(_rng(seed, "texture").integers(0, 2**31 - 1))
    if "sensor" not in spec.vary:
        capture["sensor_seed"] = 0
    return capture, scene


def apply(config, spec: TrialSpec):
    """``config`` (a CellConfig) with its seed's trial drawn into its options (unchanged for
    the default spec, so sweeps without ``trials:`` keep their keys and numbers)."""
    if spec.default:
        return config
    capture, scene = draw(spec, config.seed, config.capture.lamp, config.capture.softboxes)
    if "texture_seed" in scene and not any(f.name == "texture_seed" for f in dataclasses.fields(config.scene)):
        scene.pop("texture_seed")  # photographs have no texture to draw
    return dataclasses.replace(config, capture=dataclasses.replace(config.capture, **capture),
                               scene=dataclasses.replace(config.scene, **scene), trials=spec.vary)
