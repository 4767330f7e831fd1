"""Any specimen or calibration part as a triangle mesh: ``scene: {type: mesh, mesh: part.ply}``.

The file (PLY or OBJ, read with trimesh) is in millimetres, z up, resting on the turntable
(its lowest point at z = 0) about the turntable axis. Its surface is rendered with its own
vertex colours (``surface: vertex``), its own texture (``surface: texture``: an OBJ's UVs and
material image) or a procedural solid pattern (``surface: procedural``, the default: the
mesh is subdivided until its edges are a third of ``texture_scale_mm`` and the pattern is
evaluated at every vertex, so any mesh carries a surface SfM can match).

A mesh has no lengths of its own: it is measured by the scale bars of its targets (required),
and, as every rendered subject, by the accuracy of its cloud after alignment to the truth.
Its ground truth is points sampled uniformly over its surface (observed where the render sees
them, so self-occlusion is handled).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from harness.errors import ConfigError
from harness.options import TEXTURES, Spec, opt
from harness.subjects.base import PointTruth, Subject, SubjectOptions, TruthPoints
from harness.subjects.textures import albedo_map
from harness.userfiles import regular_file

SURFACES = ("procedural", "vertex", "texture")
#: A mesh is refused below or above these sizes (its bounding-box diagonal, mm): the file is
#: then almost surely in metres or micrometres.
MIN_SIZE_MM, MAX_SIZE_MM = 1.0, 2000.0
#: Subdivision for a procedural surface stops at this many faces.
MAX_FACES = 2_000_000
GT_POINTS = 6000
#: A point belongs to a calibrated sphere when its true position is this close to its surface.
SPHERE_TOLERANCE_MM = 0.05
MIN_SPHERE_POINTS = 10


@dataclass(frozen=True, kw_only=True)
class MeshOptions(SubjectOptions):
    """A triangle mesh on the turntable."""

    type: str = opt("mesh", Spec(str, sweep=False))
    #: The mesh file, PLY or OBJ, in mm with z up (relative to the sweep file; stored absolute).
    mesh: str = opt("", Spec(str, sweep=False))
    #: How its surface is coloured: a procedural solid pattern, the file's vertex colours, or its
    #: texture (an OBJ with UVs and a material image).
    surface: str = opt("procedural", Spec(str, choices=SURFACES))
    #: The procedural pattern (surface: procedural).
    texture: str = opt("speckle", Spec(str, choices=TEXTURES))
    #: Peak-to-peak albedo variation of the procedural pattern.
    texture_contrast: float = opt(0.8, Spec(float, lo=0.0, hi=1.0))
    #: Mean albedo of the procedural surface.
    albedo: float = opt(0.6, Spec(float, lo=0.02, hi=0.98))
    #: Calibrated spheres of the part (a ball bar, a ball plate), each ``{centre_mm: [x, y, z],
    #: diameter_mm: d}`` in the mesh's frame: measured by the VDI/VDE 2634-2 probing errors of
    #: form and size and the sphere spacing errors, scaled by the targets' reference bar.
    spheres: tuple = field(default=(), metadata={"spheres": True, "omit_default": True})

    def content_keys(self) -> dict:
        """The mesh file by content and, for an OBJ, the material and texture files it names
        (``side_files``: ``[[path relative to the mesh's folder, digest], ...]``), which the
        render reads too; an unreadable mesh keeps its path (it is refused before any cell)."""
        from harness.store.integrity import content_digest

        if not self.mesh:
            return {}
        p = Path(self.mesh)
        try:
            out: dict = {"mesh": content_digest(p)}
            sides = _side_files(p) if p.suffix.lower() == ".obj" else []
        except (OSError, ConfigError):
            return {}
        if sides:
            out["side_files"] = [[os.path.relpath(f, p.parent), content_digest(f)] for f in sides]
        return out


#: The largest mesh file read (a 3D scan of tens of millions of triangles is a few GB).
MAX_MESH_BYTES = 4 * 2**30
#: OBJ and MTL statements that name another file for the reader to open.
_SIDE_FILE_STATEMENTS = (b"mtllib", b"map_kd", b"map_ka", b"map_ks", b"map_ns", b"map_d", b"map_bump", b"bump",
                         b"disp", b"decal", b"norm", b"refl")


def _side_files(path: Path, depth: int = 0) -> list[Path]:
    """The files an OBJ names for trimesh to open (its ``mtllib`` and the materials' images),
    each checked to be a regular file before trimesh opens any (ConfigError: a FIFO there
    would block the reader). A missing one is left for trimesh to ignore."""
    out = []
    with open(path, "rb") as f:
        for line in f:
            words = line.strip().split(None, 1)
            if len(words) != 2 or words[0].lower() not in _SIDE_FILE_STATEMENTS:
                continue
            side = path.parent / words[1].split()[-1].decode("utf-8", "replace")  # options such as -s 1 1 first
            if not os.path.lexists(side):
                continue
            regular_file(side, "a material or texture file")
            out.append(side)
            if words[0].lower() == b"mtllib" and depth == 0:
                out.extend(_side_files(side, depth + 1))
    return out


@lru_cache(maxsize=16)
def _load(path: str, stamp: tuple[int, int]):
    import trimesh

    # Unprocessed first: processing drops the faces of non-finite vertices without a word.
    loaded = trimesh.load(path, force="mesh", process=False)
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise ValueError("holds no triangles")
    bad = ~np.isfinite(np.asarray(loaded.vertices, float)).all(axis=1)
    if bad.any():
        raise ValueError(f"{int(bad.sum())} vertices are not finite numbers (e.g. vertex {int(np.argmax(bad))}); "
                         f"a mesh's coordinates are millimetres")
    loaded.process()  # as trimesh.load(process=True): merged vertices, degenerate faces removed
    return loaded


def load_mesh(path: str):
    """The trimesh of a mesh file (cached while the file is unchanged); ValueError if it is not
    one: not a regular file (a FIFO would block the reader), too large, naming a side file that
    is not a regular file, or holding non-finite vertices."""
    p = Path(path)
    try:
        regular_file(p, "a PLY or OBJ mesh")
        st = p.stat()
        if st.st_size > MAX_MESH_BYTES:
            raise ValueError(f"{st.st_size} bytes; a mesh file is at most {MAX_MESH_BYTES} bytes")
        if p.suffix.lower() == ".obj":
            _side_files(p)
    except ConfigError as exc:
        why = exc.problems[0]
        raise ValueError(why[len(f"{p}: "):] if why.startswith(f"{p}: ") else why) from None
    except OSError as exc:
        raise ValueError(f"cannot read: {exc.strerror}") from None
    try:
        return _load(str(p), (st.st_size, st.st_mtime_ns))
    except ValueError:
        raise
    except Exception as exc:  # trimesh raises many kinds on a malformed file
        raise ValueError(f"not a readable PLY or OBJ mesh ({type(exc).__name__}: {str(exc)[:120]})") from None


def mesh_problems(options: MeshOptions) -> list[str]:
    """Why a mesh file cannot be a subject (empty when it can)."""
    if not options.mesh:
        return ["missing; the PLY or OBJ file of the mesh (mm, z up, resting on the turntable)"]
    if Path(options.mesh).suffix.lower() not in (".ply", ".obj"):
        return [f"{options.mesh}: not a .ply or .obj file"]
    try:
        m = load_mesh(options.mesh)
    except ValueError as exc:
        return [f"{options.mesh}: {exc}"]
    lo, hi = m.bounds
    size = float(np.linalg.norm(hi - lo))
    problems = []
    if not MIN_SIZE_MM <= size <= MAX_SIZE_MM:
        problems.append(f"{options.mesh}: {size:g} across; a mesh is in millimetres ({MIN_SIZE_MM:g} to "
                        f"{MAX_SIZE_MM:g} mm across): is it in metres or micrometres?")
    elif abs(lo[2]) > 0.005 * size:
        problems.append(f"{options.mesh}: its lowest point is at z = {lo[2]:g} mm; a mesh rests on the turntable "
                        f"at z = 0 with z up (translate it by {-lo[2]:g} mm)")
    elif math.hypot(*(lo[:2] + hi[:2]) / 2) > 0.25 * size:
        problems.append(f"{options.mesh}: its centre is {math.hypot(*(lo[:2] + hi[:2]) / 2):.1f} mm off the turntable "
                        f"axis; centre it on x = y = 0")
    visual = m.visual
    if options.surface == "vertex" and getattr(visual, "kind", None) != "vertex":
        problems.append(f"{options.mesh}: has no vertex colours (surface: vertex); use surface: procedural")
    if options.surface == "texture" and (getattr(visual, "kind", None) != "texture" or visual.uv is None
                                         or getattr(getattr(visual, "material", None), "image", None) is None):
        problems.append(f"{options.mesh}: has no texture coordinates and image (surface: texture); use surface: "
                        f"procedural")
    return problems


def solid_pattern(kind: str, points: np.ndarray, scale_mm: float, seed: int) -> np.ndarray:
    """A 3D pattern in [0, 1] at ``points (N, 3)``: value noise on a lattice of ``scale_mm``
    (two octaves; ``speckle`` sharpened into blobs, ``noise`` as is, ``plain`` 0.5), from
    hashed lattice values, so any size of mesh costs no memory beyond its points."""
    if kind == "plain":
        return np.full(len(points), 0.5)

    def octave(cell: float, salt: int) -> np.ndarray:
        q = points / cell
        i0 = np.floor(q).astype(np.int64)
        f = q - i0
        f = f * f * (3 - 2 * f)
        out = np.zeros(len(points))
        for dx in (0, 1):
            for dy in (0, 1):
                for dz in (0, 1):
                    ix, iy, iz = (i0 + [dx, dy, dz]).astype(np.uint64).T  # wraps, as a hash should
                    h = (ix * np.uint64(73856093)) ^ (iy * np.uint64(19349663)) ^ (iz * np.uint64(83492791)) \
                        ^ np.uint64((seed * 2654435761 + salt) % 2**64)
                    h = ((h * np.uint64(0x9E3779B97F4A7C15)) >> np.uint64(32)) & np.uint64(0xFFFFFFFF)
                    w = (f[:, 0] if dx else 1 - f[:, 0]) * (f[:, 1] if dy else 1 - f[:, 1]) * \
                        (f[:, 2] if dz else 1 - f[:, 2])
                    out += w * (h.astype(np.float64) / 0xFFFFFFFF)
        return out

    n = 0.7 * octave(scale_mm, 1) + 0.3 * octave(scale_mm / 2, 2)
    n = (n - n.mean()) / (n.std() + 1e-12)
    if kind == "speckle":
        return 0.5 + 0.5 * np.tanh(3.0 * n)
    return np.clip(0.5 + 0.25 * n, 0.0, 1.0)


class Mesh(Subject):
    """A mesh file on the turntable, measured by its targets."""

    name = "mesh"
    Options = MeshOptions
    VERSION = 1
    parts = ("mesh",)
    references = ()
    path_options = ("mesh",)

    @classmethod
    def check(cls, options: MeshOptions) -> list[tuple[str, str]]:
        problems = [("scene.mesh", p) for p in mesh_problems(options)]
        if not problems and options.spheres:
            lo, hi = load_mesh(options.mesh).bounds
            for k, (x, y, z, d) in enumerate(options.spheres):
                c, r = np.array([x, y, z]), d / 2
                if np.any(c - r < lo - 0.01 * d) or np.any(c + r > hi + 0.01 * d):
                    problems.append((f"scene.spheres[{k}]", f"a sphere of {d:g} mm at {[x, y, z]} does not fit in "
                                                            f"the mesh's bounds {lo.round(2).tolist()} to "
                                                            f"{hi.round(2).tolist()}: is it in the mesh's frame?"))
        return problems

    @property
    def trimesh(self):
        return load_mesh(self.options.mesh)

    # -- size --------------------------------------------------------------------------------

    def footprint_radius_mm(self) -> float:
        v = self.trimesh.vertices
        return float(np.hypot(v[:, 0], v[:, 1]).max()) * 1.02 + 0.5

    def turntable_radius_mm(self) -> float:
        return 1.2 * self.footprint_radius_mm() + 5.0

    def look_at_mm(self) -> np.ndarray:
        return np.array([0.0, 0.0, float(self.trimesh.bounds[1, 2]) / 2.0])

    def diagonal_mm(self) -> float:
        lo, hi = self.trimesh.bounds
        return float(np.linalg.norm(hi - lo))

    # -- rendering ---------------------------------------------------------------------------

    def surface_mesh(self):
        """``(vertices, faces, colours or None, uv or None, texture image or None)`` as rendered."""
        import trimesh

        m, o = self.trimesh, self.options
        if o.surface == "vertex":
            colours = np.asarray(m.visual.vertex_colors[:, :3], float) / 255.0
            return m.vertices, m.faces, _linear(colours), None, None
        if o.surface == "texture":
            image = np.asarray(m.visual.material.image.convert("RGB"), float) / 255.0
            return m.vertices, m.faces, None, np.asarray(m.visual.uv, float), _linear(image)
        v, f = np.asarray(m.vertices, float), np.asarray(m.faces)
        target = o.texture_scale_mm / 3.0
        while True:
            longest = np.linalg.norm(v[f] - v[np.roll(f, 1, axis=1)], axis=2).max(initial=0)
            if longest <= target or 4 * len(f) > MAX_FACES:
                break
            v, f = trimesh.remesh.subdivide(v, f)
        p = solid_pattern(o.texture, v, o.texture_scale_mm, o.texture_seed)
        return v, f, albedo_map(p, o.albedo, o.texture_contrast, (0.95, 0.95, 1.0)), None, None

    def shapes(self, ctx) -> dict[str, dict]:
        mi = ctx.mi
        v, f, colours, uv, image = self.surface_mesh()
        mesh = mi.Mesh("mesh", len(v), len(f), has_vertex_normals=False, has_vertex_texcoords=uv is not None)
        params = mi.traverse(mesh)
        params["vertex_positions"] = np.asarray(v, np.float32).ravel()
        params["faces"] = np.asarray(f, np.uint32).ravel()
        if uv is not None:  # OBJ's v runs up the image, Mitsuba's down
            params["vertex_texcoords"] = np.stack([uv[:, 0], 1.0 - uv[:, 1]], axis=1).astype(np.float32).ravel()
        params.update()
        if colours is not None:
            mesh.add_attribute("vertex_color", 3, np.asarray(colours, np.float32).ravel())
            reflectance = {"type": "mesh_attribute", "name": "vertex_color"}
        else:
            reflectance = ctx.bitmap(np.ascontiguousarray(image, dtype=np.float32))
        path = ctx.folder / "mesh.ply"
        mesh.write_ply(str(path))
        return {"mesh": {"type": "ply", "filename": str(path), "bsdf": {"type": "diffuse", "reflectance": reflectance}}}

    # -- ground truth and measurement --------------------------------------------------------

    def known_lengths(self) -> dict[str, float]:
        return {}

    def truth_points(self) -> TruthPoints:
        import trimesh

        pts, _ = trimesh.sample.sample_surface(self.trimesh, GT_POINTS, seed=self.options.texture_seed)
        return TruthPoints(np.asarray(pts, float), ("mesh",) * len(pts), None, tolerance_mm=0.05)

    def measure(self, points: PointTruth, known: dict[str, float], reference) -> dict:
        return {"mean_abs_pct_error": math.nan, "reference_length": "",
                "measure_notes": f"{len(points.of('mesh'))} points on the mesh; measured by its targets"}

    def sphere_points(self, points: PointTruth) -> list[np.ndarray]:
        """Each calibrated sphere's reconstructed points: those whose true position lies on its
        surface (within the ground truth's tolerance), not elsewhere on the part."""
        out = []
        ok = np.all(np.isfinite(points.gt_xyz), axis=1)
        for x, y, z, d in self.options.spheres:
            radial = np.abs(np.linalg.norm(points.gt_xyz - [x, y, z], axis=1) - d / 2)
            out.append(points.xyz[ok & (radial <= SPHERE_TOLERANCE_MM)])
        return out

    def vdi(self, points: PointTruth, scale_mm: float) -> dict:
        """VDI/VDE 2634-2 on the calibrated spheres: ``sphere_<k>_form_mm`` (P_F),
        ``sphere_<k>_size_mm`` (P_S), their points, and ``sphere_spacing_<a>_<b>_mm`` (SD) of
        every pair, in mm by the targets' scale; NaN where a sphere has too few points."""
        from harness.metrics import sphere_probing, sphere_spacing_error

        spheres = self.options.spheres
        if not spheres:
            return {}
        row, centres = {}, []
        for k, (pts, (_x, _y, _z, d)) in enumerate(zip(self.sphere_points(points), spheres)):
            row[f"sphere_{k}_points"] = len(pts)
            if len(pts) >= MIN_SPHERE_POINTS and math.isfinite(scale_mm):
                probed = sphere_probing(pts * scale_mm, d)
                row[f"sphere_{k}_form_mm"], row[f"sphere_{k}_size_mm"] = probed["form"], probed["size"]
                centres.append(probed["centre"])
            else:
                row[f"sphere_{k}_form_mm"] = row[f"sphere_{k}_size_mm"] = math.nan
                centres.append(None)
        for a in range(len(spheres)):
            for b in range(a + 1, len(spheres)):
                calibrated = float(np.linalg.norm(np.subtract(spheres[a][:3], spheres[b][:3])))
                row[f"sphere_spacing_{a}_{b}_mm"] = (sphere_spacing_error(centres[a], centres[b], calibrated)
                                                     if centres[a] is not None and centres[b] is not None
                                                     else math.nan)
        return row


def _linear(srgb: np.ndarray) -> np.ndarray:
    """sRGB-encoded colours (files store them so) as linear reflectance."""
    srgb = np.clip(srgb, 0.0, 1.0)
    return np.where(srgb <= 0.04045, srgb / 12.92, ((srgb + 0.055) / 1.055) ** 2.4)
