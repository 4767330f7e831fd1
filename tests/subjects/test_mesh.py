"""The mesh subject: its file's checks, the procedural surface, a render's labels and positions
on the mesh, and lists of scenes."""

import numpy as np
import pytest
import trimesh

from harness.errors import ConfigError
from harness.subjects.mesh import Mesh, MeshOptions, mesh_problems, solid_pattern
from harness.sweep.parser import parse_sweep

ROOT = __import__("pathlib").Path(__file__).resolve().parents[2]
BLOCK = str(ROOT / "scenes" / "meshes" / "stepped-block.ply")
RING = "turntable-ring"


def _problems(doc, base=None):
    with pytest.raises(ConfigError) as exc:
        parse_sweep(doc, "s.yaml", base=base)
    return exc.value.problems


def test_the_shipped_meshes_are_watertight_in_mm_on_the_turntable():
    for name in ("stepped-block", "cylinder"):
        m = trimesh.load(ROOT / "scenes" / "meshes" / f"{name}.ply", force="mesh")
        assert m.is_watertight and m.bounds[0, 2] == 0.0 and np.allclose((m.bounds[0, :2] + m.bounds[1, :2]) / 2, 0)
        assert mesh_problems(MeshOptions(mesh=str(ROOT / "scenes" / "meshes" / f"{name}.ply"))) == []


@pytest.mark.parametrize("make, fragment", [
    (lambda p: None, "cannot read"),
    (lambda p: p.write_text("ply\nthis is no mesh\n"), "not a readable PLY or OBJ mesh"),
    (lambda p: trimesh.creation.box(extents=[0.04, 0.03, 0.02]).apply_translation([0, 0, 0.01]).export(p),
     "is it in metres or micrometres?"),
    (lambda p: trimesh.creation.box(extents=[40, 30, 20]).export(p), "its lowest point is at z = -10 mm"),
    (lambda p: trimesh.creation.box(extents=[40, 30, 20]).apply_translation([30, 0, 10]).export(p),
     "off the turntable axis"),
])
def test_a_bad_mesh_file_says_why(tmp_path, make, fragment):
    path = tmp_path / "part.ply"
    make(path)
    problems = mesh_problems(MeshOptions(mesh=str(path)))
    assert any(fragment in p for p in problems), problems


def test_a_mesh_without_colours_cannot_use_them_and_needs_targets(tmp_path):
    assert any("has no vertex colours" in p for p in mesh_problems(MeshOptions(mesh=BLOCK, surface="vertex")))
    assert any("has no texture coordinates" in p for p in mesh_problems(MeshOptions(mesh=BLOCK, surface="texture")))
    problems = _problems({"name": "m", "scene": {"type": "mesh", "mesh": BLOCK}})
    assert any("scene.targets: missing; a mesh has no lengths of its own" in p for p in problems), problems
    problems = _problems({"name": "m", "scene": {"type": "mesh", "mesh": "nope.ply", "targets": RING}}, tmp_path)
    assert any("scene.mesh: " in p and "nope.ply: cannot read" in p for p in problems), problems
    problems = _problems({"name": "m", "scene": {"type": "mesh", "mesh": BLOCK, "targets": RING},
                          "measurement": {"reference": "x1"}})
    assert any("a mesh has no lengths of its own; the reference of its scale bars" in p for p in problems)


def test_a_mesh_path_is_found_from_the_project_and_stored_absolute():
    sweep = parse_sweep({"name": "m", "scene": {"type": "mesh", "mesh": "scenes/meshes/cylinder.ply",
                                                "targets": RING}}, "s.yaml", base=ROOT / "sweeps")
    assert sweep.cells[0].config.scene.mesh == str(ROOT / "scenes" / "meshes" / "cylinder.ply")
    assert sweep.document["scene"]["mesh"] == sweep.cells[0].config.scene.mesh


def test_the_procedural_pattern_is_seeded_bounded_and_varies_on_the_scale_asked():
    rng = np.random.default_rng(1)
    pts = rng.uniform(-20, 20, (5000, 3))
    a = solid_pattern("speckle", pts, 1.5, seed=0)
    assert np.array_equal(a, solid_pattern("speckle", pts, 1.5, seed=0))
    assert not np.array_equal(a, solid_pattern("speckle", pts, 1.5, seed=1))
    assert a.min() >= 0 and a.max() <= 1 and a.std() > 0.3  # blobs: mostly near 0 or 1
    near = pts + [0.05, 0, 0]  # far below the feature size: nearly the same value
    assert np.mean(np.abs(solid_pattern("speckle", near, 1.5, 0) - a)) < 0.05
    assert np.all(solid_pattern("plain", pts, 1.5, 0) == 0.5)


def test_the_procedural_surface_is_subdivided_to_a_third_of_the_feature_size():
    v, f, colours, uv, image = Mesh(MeshOptions(mesh=BLOCK, texture_scale_mm=3.0)).surface_mesh()
    edges = np.linalg.norm(v[f[:, [0, 1, 2]]] - v[f[:, [1, 2, 0]]], axis=2)
    assert edges.max() <= 1.0 + 1e-9 and colours.shape == (len(v), 3) and uv is None


def test_a_list_of_scenes_is_one_axis_of_subjects():
    sweep = parse_sweep({"name": "m", "scene": [{"preset": "cuboid-paper", "targets": RING}, "stepped-block",
                                                {"type": "mesh", "mesh": BLOCK, "targets": RING}],
                         "preprocess": [{"op": "clahe", "clip_limit": [1.0, 2.0]}]}, "s.yaml", base=ROOT / "sweeps")
    assert sweep.axes[0].path == "scene" and sweep.axes[0].values == ("cuboid-paper", "stepped-block", "mesh-stepped-block")
    assert [c.config.scene.type for c in sweep.cells] == ["cuboid"] * 2 + ["mesh"] * 4
    assert sweep.cells[0].cell_id.startswith("0000-cuboid-paper-clip1-s0-")
    assert isinstance(sweep.document["scene"], list) and sweep.document["scene"][1]["type"] == "mesh"
    # The saved sweep (what workers and reruns read) names the scenes as this one did.
    again = parse_sweep(sweep.document, "saved.yaml")
    assert [c.cell_id for c in again.cells] == [c.cell_id for c in sweep.cells]
    named = parse_sweep({"name": "m", "scene": [{"label": "mine", "type": "cuboid"}, {"type": "cuboid"}]}, "s.yaml")
    assert named.axes[0].values == ("mine", "cuboid")
    assert any("scene[0].label: 'a b' is not accepted" in p
               for p in _problems({"name": "m", "scene": [{"label": "a b", "type": "cuboid"}]}))


def test_a_listed_scene_cannot_sweep_its_own_options():
    problems = _problems({"name": "m", "scene": [{"type": "cuboid", "texture_contrast": [0.2, 0.8]}, {"type": "cuboid"}]})
    assert any("scene[0]: sweeps scene.texture_contrast; a scene in a list of scenes cannot sweep" in p
               for p in problems), problems
    problems = _problems({"name": "m", "scene": [{"type": "cuboid", "wing_opacity": 0.3}]})
    assert any(p.startswith("s.yaml: scene[0].wing_opacity: unknown key") for p in problems), problems


def test_targets_must_be_clear_of_the_subject():
    import copy

    import yaml

    ring = yaml.safe_load((ROOT / "scenes" / "targets" / "turntable-ring.yaml").read_text())
    close = copy.deepcopy(ring)
    close["markers"][0]["at_mm" if "at_mm" in close["markers"][0] else "at_mm"] = [30.0, 0.0]
    for m in close["markers"]:
        if True in m:
            m["on"] = m.pop(True)
    problems = _problems({"name": "m", "scene": {"type": "cuboid", "targets": close}})
    assert any("markers[0] (id 0): at 30.0 mm from the axis its printed square reaches" in p and "under the subject" in p
               for p in problems), problems
    face = copy.deepcopy(close)
    face["markers"][0].update(on="+x", at_mm=[0.0, 0.0])
    parse_sweep({"name": "m", "scene": {"type": "cuboid", "targets": face}}, "s.yaml")  # fits on the +x face
    face["markers"][0].update(on="wing")
    problems = _problems({"name": "m", "scene": {"type": "cuboid", "targets": face}})
    assert any("on: 'wing' is not accepted; accepted: turntable, pose or a face: +x, -x, +y, -y, top" in p
               for p in problems), problems
    problems = _problems({"name": "m", "scene": {"type": "dragonfly", "targets": face}})
    assert any("(this subject has no flat faces)" in p for p in problems), problems


def test_a_mesh_is_keyed_by_its_files_content_not_its_name(tmp_path):
    import os
    import shutil

    import yaml

    from harness.options import CaptureOptions
    from harness.render.capture import render_key
    from harness.targets.spec import parse_targets

    ring = parse_targets(yaml.safe_load((ROOT / "scenes/targets/turntable-ring.yaml").read_text()))
    path = tmp_path / "part.ply"
    shutil.copyfile(BLOCK, path)
    opts = MeshOptions(mesh=str(path), targets=ring)
    first = render_key(opts, CaptureOptions())
    assert render_key(opts, CaptureOptions()) == first
    shutil.copyfile(ROOT / "scenes/meshes/cylinder.ply", path)
    os.utime(path, ns=(1, 1))  # a new content under the old name
    assert render_key(opts, CaptureOptions()) != first


def _textured_box(tmp_path):
    """A 20 mm box resting on z = 0 whose texture is black on the image's top half, white below,
    with UVs mapping v = z / 20 (OBJ's v runs up the image): its upper half should render dark."""
    from PIL import Image

    box = trimesh.creation.box(extents=[20, 20, 20])
    box.apply_translation([0, 0, 10])
    box = box.subdivide()
    uv = np.stack([(box.vertices[:, 0] + box.vertices[:, 1] + 20) / 40, box.vertices[:, 2] / 20], axis=1)
    img = np.full((64, 64, 3), 230, np.uint8)
    img[:32] = 20  # the image's top rows: v near 1, the box's top
    box.visual = trimesh.visual.TextureVisuals(uv=uv, image=Image.fromarray(img))
    box.export(tmp_path / "box.obj")
    return tmp_path / "box.obj"


def test_a_textured_obj_is_keyed_by_its_texture_and_its_cells_by_content(tmp_path):
    """A new texture image under the old name gives new renders (the render reads it) and new
    cells; the same files in another folder give the same cells."""
    import os
    import shutil

    from PIL import Image

    from harness.options import CaptureOptions
    from harness.render.capture import render_key

    (tmp_path / "a").mkdir()
    obj = _textured_box(tmp_path / "a")
    shutil.copytree(tmp_path / "a", tmp_path / "b")
    doc = {"name": "m", "scene": {"type": "mesh", "mesh": "box.obj", "surface": "texture",
                                  "targets": str(ROOT / "scenes/targets/turntable-ring.yaml")}}
    ids = [[c.cell_id for c in parse_sweep(doc, "s.yaml", base=tmp_path / w).cells] for w in "ab"]
    assert ids[0] == ids[1]
    opts = MeshOptions(mesh=str(obj), surface="texture")
    sides = opts.content_keys()["side_files"]
    assert {name for name, _ in sides} >= {"material.mtl"} and len(sides) >= 2, sides
    first = render_key(opts, CaptureOptions())
    image = tmp_path / "a" / next(name for name, _ in sides if name.endswith(".png"))
    Image.fromarray(np.zeros((64, 64, 3), np.uint8)).save(image)
    os.utime(image, ns=(1, 1))
    assert render_key(opts, CaptureOptions()) != first
    assert [c.cell_id for c in parse_sweep(doc, "s.yaml", base=tmp_path / "a").cells] != ids[0]


def test_a_textured_obj_and_a_coloured_ply_give_their_own_surfaces(tmp_path):
    obj = _textured_box(tmp_path)
    assert mesh_problems(MeshOptions(mesh=str(obj), surface="texture")) == []
    v, f, colours, uv, image = Mesh(MeshOptions(mesh=str(obj), surface="texture")).surface_mesh()
    assert colours is None and uv.shape == (len(v), 2) and image.shape == (64, 64, 3)
    ply = trimesh.creation.box(extents=[20, 20, 20])
    ply.apply_translation([0, 0, 10])
    ply.visual.vertex_colors = np.tile([255, 0, 0, 255], (len(ply.vertices), 1))
    ply.export(tmp_path / "red.ply")
    v, f, colours, uv, image = Mesh(MeshOptions(mesh=str(tmp_path / "red.ply"), surface="vertex")).surface_mesh()
    assert np.allclose(colours, [1.0, 0.0, 0.0]) and uv is None


@pytest.mark.slow
def test_a_textured_mesh_renders_the_right_way_up_and_labels_its_pixels(tmp_path):
    from harness.options import CaptureOptions
    from harness.render.rig import Renderer
    from harness.render.sensor import sensor

    obj = _textured_box(tmp_path)
    subject = Mesh(MeshOptions(mesh=str(obj), surface="texture"))
    capture = CaptureOptions(resolution=(160, 120), spp=2, noise=0.0, full_well=0.0, elevation_deg=0.0,
                             distance_mm=120.0)
    renderer = Renderer(subject, capture)
    try:
        rgb, position, labels = renderer.render(0.0)
    finally:
        renderer.close()
    on_mesh = labels == subject.part_ids()["mesh"]
    assert on_mesh.sum() > 500
    # Every pixel labelled mesh sees a point on the box's surface.
    p = position[on_mesh]
    dist = np.abs(np.maximum.reduce([np.abs(p[:, 0]) - 10, np.abs(p[:, 1]) - 10, np.abs(p[:, 2] - 10) - 10]))
    assert dist.max() < 0.01
    gray = sensor(rgb, capture, np.random.default_rng(0)).mean(axis=2)
    z = position[..., 2]
    upper, lower = on_mesh & (z > 12), on_mesh & (z < 8)
    assert gray[upper].mean() < 0.5 * gray[lower].mean()  # the image's top is the box's top
