"""The subject interface: what the rest of harness may know about a specimen on the turntable.

A subject is a class deriving from :class:`Subject`, constructed from its options (a frozen
dataclass deriving from :class:`SubjectOptions`, declared with :func:`harness.options.opt` like
every other option, so a sweep file's ``scene:`` section is validated against it field by
field). The rig (:mod:`harness.render.rig`), the capture (:mod:`harness.render.capture`) and the measurement
(:mod:`harness.pipeline.measure`) call only what is declared here and never ask which subject it is.

Everything is in the object frame: millimetres, z up along the turntable axis, the turntable's
top at z = 0, the subject standing on it and centred on the axis.

What a subject declares (see the two built-ins in this package and ``examples/stepped_block.py``
for one written as a lab would):

* ``Options``, ``VERSION`` (part of every render's cache key: bump it with any change to what
  is generated), ``parts`` (names of its labelled parts), ``references`` (lengths the model
  may be scaled to; the first is the default);
* its size: :meth:`Subject.turntable_radius_mm`, :meth:`Subject.look_at_mm`,
  :meth:`Subject.diagonal_mm`, :meth:`Subject.footprint_radius_mm`;
* its Mitsuba shapes (:meth:`Subject.shapes`, ids prefixed by a part's name) and, when one
  radiance pass is not how it is seen (the dragonfly's semi-transparent wings),
  :meth:`Subject.render`;
* its ground truth: :meth:`Subject.known_lengths` and :meth:`Subject.truth_points` (points of
  the exact COLMAP model);
* its measurement: :meth:`Subject.measure` on reconstructed points labelled by part.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from harness.options import MAX_SEED, TEXTURES, Spec, opt

#: Labels of what the rig itself shows, by value; a subject's parts follow from FIRST_PART_ID
#: in the order it declares them. The label maps of a render folder store these values and its
#: ground_truth.json names them.
RIG_PARTS = ("none", "turntable", "backdrop")
FIRST_PART_ID = len(RIG_PARTS)
PART_NAME = re.compile(r"[A-Za-z0-9+-][A-Za-z0-9_+-]{0,39}")


@dataclass(frozen=True, kw_only=True)
class SubjectOptions:
    """Options every subject has: which subject it is and what is printed around it."""

    #: The subject: ``cuboid``, ``dragonfly``, or a dotted path to a lab's own module
    #: (``mylab.subjects.vase``, or ``mylab.subjects:Vase`` to name the class).
    type: str = opt("", Spec(str, sweep=False))
    #: Seed of every procedural pattern of the scene (the subject's and the turntable's).
    texture_seed: int = opt(0, Spec(int, lo=0, hi=MAX_SEED))
    #: Typical feature size of the pattern on the subject; the turntable's is 1.5 x this.
    texture_scale_mm: float = opt(1.5, Spec(float, lo=0.05, hi=100.0))
    #: Pattern on the turntable disc, which rotates with the subject.
    turntable_texture: str = opt("speckle", Spec(str, choices=TEXTURES))
    #: Coded targets and scale bars printed on the disc or the subject's faces: a targets file
    #: (see harness.targets.spec), given in a sweep as its path or inline; null for none.
    targets: Any = field(default=None, repr=False, metadata={"targets": True, "omit_default": True})
    #: The subject's surface: ``diffuse`` (Lambertian, as its patterns are printed on matte
    #: paper) or ``plastic``: the same albedo under a glossy dielectric coat (Mitsuba's
    #: ``roughplastic``), whose highlights move over the surface between views.
    material: str = opt("diffuse", Spec(str, choices=("diffuse", "plastic")), omit_default=True)
    #: The plastic's roughness (GGX alpha): 0.05 is polished, 0.3 satin, 0.6 nearly matte.
    roughness: float = opt(0.2, Spec(float, lo=0.01, hi=1.0), omit_default=True)

    def content_keys(self) -> dict[str, Any]:
        """The files this scene names, by what they hold: option name to content digest, taking
        the place of the file's path in the cell's configuration hash (``harness.options.
        config_hash``), so the same photographs or mesh read from another folder give the same
        cell ids and one file changed gives new ones. None for a scene that names no file."""
        return {}


@dataclass(frozen=True)
class Face:
    """A flat face of a subject: centre, half-extent vectors along u and v, outward normal
    (``u x v`` points along it, so a marker on it reads the right way round from outside)."""

    name: str
    centre: np.ndarray
    u: np.ndarray
    v: np.ndarray
    normal: np.ndarray

    def matrix(self) -> list[list[float]]:
        """Mitsuba to_world of a rectangle covering the face."""
        m = np.eye(4)
        m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = self.u, self.v, self.normal, self.centre
        return m.tolist()


@dataclass(frozen=True)
class TruthPoints:
    """Object-frame points of a subject for its exact ground-truth model, with their part names.

    A point is observed in a view where it projects into the frame onto a pixel labelled with its
    part, and: with ``normals``, where its surface faces the camera; without, where the pixel's
    rendered position is within ``tolerance_mm`` (plus the pixel's footprint) of it.
    """

    points: np.ndarray  # (N, 3)
    parts: tuple[str, ...]  # (N,)
    normals: np.ndarray | None = None  # (N, 3) outward unit normals
    tolerance_mm: float = 0.05


@dataclass
class PointTruth:
    """Per reconstructed point: its xyz, the id of its majority part label and its ground-truth
    position; :meth:`of` selects a part's points by name."""

    ids: np.ndarray
    xyz: np.ndarray
    part: np.ndarray
    gt_xyz: np.ndarray  # NaN where no observation saw the subject or turntable
    vote: np.ndarray = field(default_factory=lambda: np.zeros(0))
    part_ids: dict[str, int] = field(default_factory=dict)

    def of(self, name: str) -> np.ndarray:
        """The reconstructed points labelled ``name`` (a subject part, or ``turntable``)."""
        return self.xyz[self.part == self.part_ids[name]]


class Subject:
    """Base class of every subject. Subclasses set the class attributes and implement the
    methods that raise NotImplementedError; the others have working defaults."""

    #: Name in messages and tables (the registry name of a built-in).
    name: ClassVar[str] = ""
    #: The option dataclass, deriving from SubjectOptions.
    Options: ClassVar[type] = SubjectOptions
    #: Part of every render's cache key: bump it with any change to what is generated.
    VERSION: ClassVar[int] = 1
    #: Names of the subject's labelled parts (the rig's are RIG_PARTS).
    parts: ClassVar[tuple[str, ...]] = ()
    #: Lengths the model may be scaled to; the first is the default reference. A subject with
    #: none (a mesh) is measured by its targets' scale bars alone.
    references: ClassVar[tuple[str, ...]] = ()
    #: False for a subject that is photographed, not rendered (harness.subjects.photos): it has
    #: no shapes and no ground truth, only images and targets.
    rendered: ClassVar[bool] = True

    def __init__(self, options: SubjectOptions):
        self.options = options

    # -- validation -------------------------------------------------------------------------

    @classmethod
    def check(cls, options: SubjectOptions) -> list[tuple[str, str]]:
        """Problems of a combination of options each valid on its own, as ``(key, message)``."""
        return []

    @classmethod
    def input_files(cls, options: SubjectOptions) -> list:
        """Photographs the subject reads, which the commands decode completely once before any
        work (a truncated file is refused there, not in a cell); none for a rendered subject."""
        return []

    # -- part labels ------------------------------------------------------------------------

    @classmethod
    def part_ids(cls) -> dict[str, int]:
        """Every label value by name: the rig's parts, then this subject's."""
        names = RIG_PARTS + tuple(cls.parts)
        return {name: i for i, name in enumerate(names)}

    @classmethod
    def part_of_shape(cls, shape_id: str) -> str | None:
        """The part a Mitsuba shape id belongs to: the longest part name it starts with
        (followed by the end or ``_``), None if none."""
        best = None
        for part in cls.parts:
            if shape_id == part or shape_id.startswith(part + "_"):
                if best is None or len(part) > len(best):
                    best = part
        return best

    # -- size and placement on the rig -------------------------------------------------------

    def turntable_radius_mm(self) -> float:
        """Radius of the turntable disc the subject stands on."""
        raise NotImplementedError

    def look_at_mm(self) -> np.ndarray:
        """The point on the turntable axis the camera looks at."""
        raise NotImplementedError

    def diagonal_mm(self) -> float:
        """Size of the subject for relative errors (the diagonal of its bounding box)."""
        raise NotImplementedError

    def footprint_radius_mm(self) -> float:
        """Radius about the axis beyond which the turntable top is free of the subject (the
        ground-truth model samples the disc from there out)."""
        raise NotImplementedError

    def disc_radius_mm(self) -> float:
        """The turntable disc as rendered: the subject's own radius, widened (by 2 mm beyond the
        farthest corner) to hold targets printed on it. Not for subclasses to override."""
        radius = self.turntable_radius_mm()
        targets = self.options.targets
        if targets is not None:
            from harness.targets.markers import disc_extent_mm

            radius = max(radius, disc_extent_mm(targets) + 2.0)
        return radius

    def flat_faces(self) -> dict[str, Face]:
        """Flat faces a target may be printed on, by name (each a part of the subject)."""
        return {}

    # -- rendering ---------------------------------------------------------------------------

    def shapes(self, ctx: Any) -> dict[str, dict]:
        """Mitsuba shape dicts in the object frame, each id prefixed by its part's name.

        ``ctx`` (see :class:`harness.render.rig.ShapeContext`) gives ``mi`` (the Mitsuba module),
        ``bitmap(array)`` (a texture), ``folder`` (a temporary folder for meshes), ``rng`` (the
        scene's texture generator, seeded by ``texture_seed``, shared with the turntable's
        pattern which is drawn after this returns) and ``px_per_mm`` (texture resolution).
        Called once per renderer.
        """
        raise NotImplementedError

    def texture_px_per_mm(self) -> float:
        """Texels per millimetre the subject's finest surface detail needs (a print's layer
        lines); the rig draws every pattern at no less (nor under its own minimum)."""
        return 0.0

    def opacity(self) -> dict[str, np.ndarray]:
        """Shape id -> opacity map (in the shape's texture coordinates) of semi-transparent
        shapes; the label pass returns it per pixel (see :meth:`render`)."""
        return {}

    def render(self, view: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One view: linear RGB radiance ``(H, W, 3) float32``, object-frame position
        ``(H, W, 3)`` (0 where nothing is hit) and part labels ``(H, W) uint8``.

        ``view`` (see :class:`harness.render.rig.View`) renders the rig with this subject at one
        turntable angle. The default: one radiance pass, and positions and labels from the shape
        hit at each pixel centre.
        """
        scene = view.load()
        rgb = view.radiance(scene)
        position, labels, _ = view.labelled()
        return rgb, position, labels

    # -- ground truth ------------------------------------------------------------------------

    def known_lengths(self) -> dict[str, float]:
        """Every length the measurement reports, by name, in millimetres."""
        raise NotImplementedError

    def truth_points(self) -> TruthPoints:
        """Points of the subject for the exact ground-truth model (the turntable's are added)."""
        raise NotImplementedError

    # -- measurement -------------------------------------------------------------------------

    def measure(self, points: PointTruth, known: dict[str, float], reference: str) -> dict:
        """The table columns of a measurement on labelled reconstructed points (any units):
        at least ``mean_abs_pct_error`` (NaN when unmeasurable), ``reference_length`` and
        ``measure_notes`` (why a length is missing)."""
        raise NotImplementedError

    def vdi(self, points: PointTruth, scale_mm: float) -> dict:
        """Accuracy figures that need the model's scale from outside the subject (its targets'
        reference bar, ``scale_mm`` mm per model unit; NaN when there is none), such as a ball
        bar's VDI/VDE 2634-2 sphere errors. None by default; a subject that scales itself (the
        cuboid's flatness) reports them in :meth:`measure`."""
        return {}


def class_problems(cls: type) -> list[str]:
    """Why ``cls`` cannot serve as a subject (empty when it can)."""
    if not (isinstance(cls, type) and issubclass(cls, Subject)):
        return [f"{cls!r} is not a subclass of harness.subjects.Subject"]
    problems = []
    import dataclasses

    opts = getattr(cls, "Options", None)
    if not (isinstance(opts, type) and issubclass(opts, SubjectOptions) and dataclasses.is_dataclass(opts)):
        problems.append("its Options is not a dataclass deriving from harness.subjects.SubjectOptions")
    if not isinstance(cls.VERSION, int) or isinstance(cls.VERSION, bool):
        problems.append(f"its VERSION {cls.VERSION!r} is not an integer")
    parts = cls.parts
    if not parts or not all(isinstance(p, str) and PART_NAME.fullmatch(p) for p in parts):
        problems.append(f"its parts {parts!r} are not a non-empty tuple of names (letters, digits, _, + and -)")
    elif set(parts) & set(RIG_PARTS) or len(set(parts)) != len(parts):
        problems.append(f"its parts {parts!r} repeat a name or use one of the rig's ({', '.join(RIG_PARTS)})")
    elif len(parts) + FIRST_PART_ID > 255:
        problems.append(f"it has {len(parts)} parts; labels are 8-bit")
    if not isinstance(cls.references, tuple) or not all(isinstance(r, str) for r in cls.references):
        problems.append(f"its references {cls.references!r} are not a tuple of length names")
    if not cls.rendered:
        return problems
    for method in ("turntable_radius_mm", "look_at_mm", "diagonal_mm", "footprint_radius_mm", "shapes",
                   "known_lengths", "truth_points", "measure"):
        if getattr(cls, method, None) is getattr(Subject, method):
            problems.append(f"it does not implement {method}()")
    return problems
