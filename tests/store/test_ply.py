"""Reading other tools' PLY files: every layout the format allows for a point cloud reads to the
same points (known answers written byte by byte here, not by the reader's own writer)."""

from __future__ import annotations

import numpy as np
import pytest

from harness.store.ply import read_ply

XYZ = np.array([[1.5, -2.0, 3.25], [4.0, 5.5, -6.0], [0.0, 0.125, 7.0]])
RGB = np.array([[255, 0, 10], [1, 2, 3], [90, 80, 70]], np.uint8)
VERTEX_HEADER = ("element vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                 "property uchar red\nproperty uchar green\nproperty uchar blue\n")


def _binary_vertices(order: str) -> bytes:
    rec = np.zeros(3, [("x", f"{order}f4"), ("y", f"{order}f4"), ("z", f"{order}f4"), ("r", "u1"), ("g", "u1"),
                       ("b", "u1")])
    for k, c in enumerate("xyz"):
        rec[c] = XYZ[:, k]
    rec["r"], rec["g"], rec["b"] = RGB.T
    return rec.tobytes()


def _faces(order: str) -> bytes:
    """Two faces, a triangle and a quad: ``property list uchar int vertex_indices``."""
    return (np.uint8(3).tobytes() + np.array([0, 1, 2], f"{order}i4").tobytes()
            + np.uint8(4).tobytes() + np.array([0, 1, 2, 0], f"{order}i4").tobytes())


def _check(cloud):
    np.testing.assert_array_equal(cloud.xyz, XYZ)  # every value is exact in float32
    np.testing.assert_array_equal(cloud.rgb, RGB)
    assert (cloud.view == -1).all() and cloud.names == ()


@pytest.mark.parametrize("order, fmt", [("<", "binary_little_endian"), (">", "binary_big_endian")])
def test_binary_in_either_byte_order(tmp_path, order, fmt):
    path = tmp_path / "cloud.ply"
    path.write_bytes(f"ply\nformat {fmt} 1.0\n{VERTEX_HEADER}end_header\n".encode() + _binary_vertices(order))
    _check(read_ply(path))


def test_ascii_with_crlf_line_ends(tmp_path):
    rows = "".join(f"{x:g} {y:g} {z:g} {r} {g} {b}\r\n" for (x, y, z), (r, g, b) in zip(XYZ, RGB))
    text = f"ply\nformat ascii 1.0\n{VERTEX_HEADER}end_header\n".replace("\n", "\r\n") + rows
    (tmp_path / "cloud.ply").write_bytes(text.encode())
    _check(read_ply(tmp_path / "cloud.ply"))


@pytest.mark.parametrize("order, fmt", [("<", "binary_little_endian"), (">", "binary_big_endian")])
def test_other_elements_before_and_after_the_vertices(tmp_path, order, fmt):
    """A camera element (fixed size) and faces (list properties) before the vertices are
    skipped by their declared sizes; faces after them are never read."""
    camera = np.array([(1.0, 2.0, 3.0)], [("view_px", f"{order}f4"), ("view_py", f"{order}f4"), ("view_pz", f"{order}f4")])
    faces_header = "element face 2\nproperty list uchar int vertex_indices\n"
    header = (f"ply\nformat {fmt} 1.0\ncomment made by hand\nelement camera 1\nproperty float view_px\n"
              f"property float view_py\nproperty float view_pz\n{faces_header}{VERTEX_HEADER}{faces_header}end_header\n")
    path = tmp_path / "cloud.ply"
    path.write_bytes(header.encode() + camera.tobytes() + _faces(order) + _binary_vertices(order) + _faces(order))
    _check(read_ply(path))


@pytest.mark.parametrize("last", [3, 4])
def test_a_mesh_of_triangles_before_the_vertices_is_skipped_by_its_size(tmp_path, last):
    """5000 faces (a list and a scalar each) ahead of the vertices: all triangles are skipped
    at once; a quad as the last face makes the lengths vary and the records are walked."""
    order, n = "<", 5000
    counts = np.full(n, 3)
    counts[-1] = last
    faces = b"".join(np.uint8(k).tobytes() + np.arange(k, dtype="<i4").tobytes() + np.uint8(7).tobytes()
                     for k in counts)
    header = (f"ply\nformat binary_little_endian 1.0\nelement face {n}\nproperty list uchar int vertex_indices\n"
              f"property uchar flags\n{VERTEX_HEADER}end_header\n")
    path = tmp_path / "mesh.ply"
    path.write_bytes(header.encode() + faces + _binary_vertices(order))
    _check(read_ply(path))
    path.write_bytes(header.encode() + faces[:-3])
    with pytest.raises(ValueError, match="truncated in element 'face'"):
        read_ply(path)


def test_ascii_elements_before_the_vertices(tmp_path):
    rows = "".join(f"{x:g} {y:g} {z:g} {r} {g} {b}\n" for (x, y, z), (r, g, b) in zip(XYZ, RGB))
    text = (f"ply\nformat ascii 1.0\nelement camera 1\nproperty float f\nelement face 1\n"
            f"property list uchar int vertex_indices\n{VERTEX_HEADER}end_header\n7.5\n3 0 1 2\n{rows}")
    (tmp_path / "cloud.ply").write_text(text)
    _check(read_ply(tmp_path / "cloud.ply"))


def test_damaged_elements_are_refused_by_name(tmp_path):
    header = f"ply\nformat binary_big_endian 1.0\nelement face 2\nproperty list uchar int vertex_indices\n{VERTEX_HEADER}"
    path = tmp_path / "cloud.ply"
    path.write_bytes((header + "end_header\n").encode() + _faces(">")[:7])  # the faces cut short
    with pytest.raises(ValueError, match="truncated in element 'face'"):
        read_ply(path)
    path.write_bytes((header + "end_header\n").encode() + _faces(">") + _binary_vertices(">")[:20])
    with pytest.raises(ValueError, match="truncated"):
        read_ply(path)
    path.write_text("ply\nformat ascii 1.0\nelement vertex 1\nproperty list uchar float x\nend_header\n1 2\n")
    with pytest.raises(ValueError, match="list properties"):
        read_ply(path)
    path.write_text("ply\nformat ascii 1.0\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n3 0 1 2\n")
    with pytest.raises(ValueError, match="no vertex element"):
        read_ply(path)
