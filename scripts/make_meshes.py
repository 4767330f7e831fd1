"""Write the shipped meshes of scenes/meshes/ (run from the project root; the files are
committed, this says how they were made): a stepped block, a cylinder and a ball bar, in mm, z up, resting
on the turntable at z = 0 and centred on its axis."""

from pathlib import Path

import numpy as np
import trimesh

OUT = Path(__file__).resolve().parents[1] / "scenes" / "meshes"


def stepped_block(width=40.0, depth=30.0, low=10.0, high=20.0) -> trimesh.Trimesh:
    """A block of ``width`` x ``depth`` whose +x half is ``low`` tall and -x half ``high``:
    the profile in x, z extruded along y, watertight (no T-junctions)."""
    w, d = width / 2, depth / 2
    profile = [(-w, 0), (w, 0), (w, low), (0, low), (0, high), (-w, high), (-w, low)]
    tris = [(0, 1, 2), (0, 2, 3), (0, 3, 6), (6, 3, 4), (6, 4, 5)]  # the profile's triangles
    n = len(profile)
    verts = [(x, -d, z) for x, z in profile] + [(x, d, z) for x, z in profile]
    faces = [(a, b, c) for a, b, c in tris] + [(c + n, b + n, a + n) for a, b, c in tris]
    for i in range(n):  # the walls between consecutive profile points
        j = (i + 1) % n
        faces += [(i, i + n, j + n), (i, j + n, j)]
    mesh = trimesh.Trimesh(np.array(verts), np.array(faces), process=True)
    trimesh.repair.fix_normals(mesh)
    return mesh


def cylinder(radius=15.0, height=35.0, sections=96) -> trimesh.Trimesh:
    mesh = trimesh.creation.cylinder(radius=radius, height=height, sections=sections)
    mesh.apply_translation([0, 0, height / 2])
    return mesh


def ball_bar(diameter=20.0, spacing=60.0, height=22.0, bar_radius=3.0, post_radius=4.0) -> trimesh.Trimesh:
    """A ball bar (VDI/VDE 2634-2's sphere-spacing artefact): two spheres of ``diameter``,
    centres ``spacing`` apart along x at ``height``, joined by a bar and each on a post down to
    the turntable. The parts overlap (not a boolean union): only what the camera sees matters."""
    parts = []
    for x in (-spacing / 2, spacing / 2):
        ball = trimesh.creation.icosphere(subdivisions=5, radius=diameter / 2)
        ball.apply_translation([x, 0, height])
        post_h = height - diameter / 2 + 1.0
        post = trimesh.creation.cylinder(radius=post_radius, height=post_h, sections=48)
        post.apply_translation([x, 0, post_h / 2])
        parts += [ball, post]
    bar = trimesh.creation.cylinder(radius=bar_radius, height=spacing - diameter + 2.0, sections=48)
    bar.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    bar.apply_translation([0, 0, height])
    return trimesh.util.concatenate(parts + [bar])


if __name__ == "__main__":
    OUT.mkdir(parents=True, exist_ok=True)
    for name, mesh in (("stepped-block", stepped_block()), ("cylinder", cylinder()), ("ball-bar", ball_bar())):
        assert mesh.is_watertight or name == "ball-bar", name
        mesh.export(OUT / f"{name}.ply", encoding="ascii")
        print(OUT / f"{name}.ply", len(mesh.vertices), "vertices", len(mesh.faces), "faces", mesh.bounds.tolist())
