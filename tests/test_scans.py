"""Scan readers and the datasets' ground-truth conventions."""

import os
import re

import numpy as np
import pytest
from scipy.spatial import cKDTree

from rigidbench.estimators.geometry import apply, homogeneous
from rigidbench.experiments import datasets, scans
from rigidbench.experiments.cli import main
from rigidbench.experiments.scans import ScanFormatError, read_scan

POINTS = np.array([[0.0, 1.5, -2.0], [3.25, 4.0, 5.5], [-1.0, -2.0, 0.125]])


def _header(fmt: str, before: str = "", after: str = "") -> bytes:
    return (
        f"ply\nformat {fmt} 1.0\ncomment test\n{before}element vertex 3\nproperty float x\nproperty float y\n"
        f"property float z\nproperty uchar intensity\n{after}end_header\n"
    ).encode()


def test_ascii_ply_with_an_extra_element_after_the_vertices(tmp_path):
    path = tmp_path / "a.ply"
    rows = "".join(f"{x} {y} {z} 7\n" for x, y, z in POINTS)
    path.write_bytes(
        _header("ascii", after="element range_grid 2\nproperty list uchar int vertex_indices\n")
        + rows.encode()
        + b"1 0\n0\n"
    )
    np.testing.assert_array_equal(read_scan(path), POINTS)


@pytest.mark.parametrize(("fmt", "order"), [("binary_little_endian", "<"), ("binary_big_endian", ">")])
def test_binary_ply_with_an_element_before_the_vertices(tmp_path, fmt, order):
    dtype = np.dtype([("x", order + "f4"), ("y", order + "f4"), ("z", order + "f4"), ("i", "u1")])
    vertices = np.zeros(3, dtype)
    for k, c in enumerate("xyz"):
        vertices[c] = POINTS[:, k]
    before = np.array([1.5, 2.5], dtype=order + "f8").tobytes()
    path = tmp_path / "b.ply"
    path.write_bytes(_header(fmt, before="element camera 2\nproperty double value\n") + before + vertices.tobytes())
    np.testing.assert_array_equal(read_scan(path), POINTS)


def test_ply_errors_are_clear(tmp_path):
    path = tmp_path / "c.ply"
    path.write_bytes(b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n1\n")
    with pytest.raises(ScanFormatError, match="lacks \\['y', 'z'\\]"):
        read_scan(path)
    path.write_bytes(b"not a ply\n")
    with pytest.raises(ScanFormatError, match="not a PLY"):
        read_scan(path)
    with pytest.raises(FileNotFoundError):
        read_scan(tmp_path / "absent.ply")


def test_npy_bin_and_pcd(tmp_path):
    np.save(tmp_path / "a.npy", POINTS)
    np.testing.assert_array_equal(read_scan(tmp_path / "a.npy"), POINTS)
    np.column_stack([POINTS, np.ones(3)]).astype(np.float32).tofile(tmp_path / "a.bin")
    np.testing.assert_array_equal(read_scan(tmp_path / "a.bin"), POINTS)
    import open3d as o3d

    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(POINTS))
    o3d.io.write_point_cloud(str(tmp_path / "a.pcd"), cloud)
    np.testing.assert_allclose(read_scan(tmp_path / "a.pcd"), POINTS)
    with pytest.raises(ScanFormatError, match="unknown scan format"):
        (tmp_path / "a.xyz").write_text("1 2 3\n")
        read_scan(tmp_path / "a.xyz")


def test_bunny_ground_truth_uses_the_conjugate_quaternion():
    try:
        folder = datasets.BUNNY.require(datasets.data_dir())
    except datasets.MissingDataError as error:
        pytest.skip(str(error))
    pair = datasets.bunny_pair(datasets.data_dir(), "bun000", "bun045")
    tree = cKDTree(pair.target)
    distances, _ = tree.query(apply(pair.T_target_source, pair.source))
    assert np.median(distances) < 0.001  # the data README: 0.33 mm
    # The other convention (rotate by the quaternion as written) does not fit.
    poses = datasets.bunny_poses(folder)
    wrong = {name: homogeneous(T[:3, :3].T, T[:3, 3]) for name, T in poses.items()}
    distances, _ = tree.query(apply(np.linalg.inv(wrong["bun000"]) @ wrong["bun045"], pair.source))
    assert np.median(distances) > 0.01


def test_lidar_pair_drops_the_no_return_markers():
    pair = datasets.lidar_pair(datasets.data_dir()) if datasets.data_dir().is_dir() else pytest.skip("no data")
    assert not (pair.source == 0).all(axis=1).any() and len(pair.source) < 69_792


def test_data_dir_precedence(tmp_path, monkeypatch):
    monkeypatch.setenv(datasets.ENVIRONMENT_VARIABLE, str(tmp_path / "env"))
    assert datasets.data_dir(tmp_path / "explicit") == tmp_path / "explicit"
    assert datasets.data_dir() == tmp_path / "env"
    monkeypatch.delenv(datasets.ENVIRONMENT_VARIABLE)
    assert datasets.data_dir() == datasets.BESIDE_THE_PROJECT


def test_missing_data_says_what_and_where(tmp_path):
    with pytest.raises(datasets.MissingDataError, match=r"missing bun.conf.*graphics.stanford.edu.*--data-dir"):
        datasets.bunny_pair(tmp_path, "bun000", "bun045")


def test_run_with_missing_data_is_skipped_with_a_message(tmp_path, capsys):
    config = os.path.join(os.path.dirname(__file__), "..", "experiments", "configs", "icp_bunny.toml")
    assert main(["run", config, "--out", str(tmp_path / "out"), "--data-dir", str(tmp_path)]) == 0  # a warning
    err = capsys.readouterr().err
    assert "skipped icp_bunny" in err and "stanford_bunny" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


# --- PLY: the header's counts must match the data --------------------------------------------------------------

VERTEX = np.dtype([("x", "f4"), ("y", "f4"), ("z", "f4"), ("intensity", "u1")])
LIST_ELEMENTS = {
    "": ("", []),
    "faces": ("element face 2\nproperty list uchar int vertex_indices\n", [[0, 1, 2], [2, 1, 0]]),
    # The Stanford scans' range grid: one list per grid cell, empty where the scanner saw nothing.
    "range_grid": ("element range_grid 4\nproperty list uchar int vertex_indices\n", [[0], [], [1], [2]]),
}
FORMATS = {"ascii": None, "binary_little_endian": "<", "binary_big_endian": ">"}


def _ply(fmt: str, declared: int = 3, after: str = "", points: np.ndarray = POINTS) -> bytes:
    """A PLY of `points` (with an intensity) whose header declares `declared` vertices, then the list element
    `after` names in LIST_ELEMENTS."""
    element, lists = LIST_ELEMENTS[after]
    header = (
        f"ply\nformat {fmt} 1.0\nelement vertex {declared}\nproperty float x\nproperty float y\n"
        f"property float z\nproperty uchar intensity\n{element}end_header\n"
    ).encode()
    order = FORMATS[fmt]
    if order is None:
        rows = "".join(f"{x} {y} {z} 7\n" for x, y, z in points)
        return header + (rows + "".join(" ".join(map(str, [len(v), *v])) + "\n" for v in lists)).encode()
    vertices = np.zeros(len(points), VERTEX.newbyteorder(order))
    for k, c in enumerate("xyz"):
        vertices[c] = points[:, k]
    faces = b"".join(np.array([len(v)], "u1").tobytes() + np.array(v, order + "i4").tobytes() for v in lists)
    return header + vertices.tobytes() + faces


def _refused(path, match: str) -> ScanFormatError:
    """read_scan(path) raises ScanFormatError matching `match`, and its message names the file."""
    with pytest.raises(ScanFormatError, match=match) as caught:
        read_scan(path)
    assert str(path) in str(caught.value)
    return caught.value


@pytest.mark.parametrize("after", list(LIST_ELEMENTS))
@pytest.mark.parametrize("fmt", list(FORMATS))
def test_ply_with_list_elements_after_the_vertices(tmp_path, fmt, after):
    path = tmp_path / "a.ply"
    path.write_bytes(_ply(fmt, after=after))
    np.testing.assert_array_equal(read_scan(path), POINTS)


@pytest.mark.parametrize("declared", [2, 4])
@pytest.mark.parametrize("after", list(LIST_ELEMENTS))
@pytest.mark.parametrize("fmt", list(FORMATS))
def test_ply_vertex_count_that_does_not_match_the_data(tmp_path, fmt, after, declared):
    path = tmp_path / "a.ply"
    path.write_bytes(_ply(fmt, declared, after))
    _refused(path, "truncated|after the last element|length|values|columns")


def test_ply_count_errors_say_what_they_found(tmp_path):
    path = tmp_path / "a.ply"
    path.write_bytes(_ply("ascii", 4))
    _refused(path, "element 'vertex' declares 4 items, the file ends after 3")
    path.write_bytes(_ply("ascii", 2))
    _refused(path, r"data after the last element 'vertex' at line 11: '-1.0 -2.0 0.125 7'")
    path.write_bytes(_ply("binary_little_endian", 2))
    _refused(path, "13 bytes after the last element 'vertex'")
    path.write_bytes(_ply("binary_little_endian", 4, "faces"))  # the vertices swallow the faces' bytes
    _refused(path, "truncated: the data ends inside an item of element 'face'")


@pytest.mark.parametrize("after", ["", "faces"])
@pytest.mark.parametrize("fmt", list(FORMATS))
def test_truncated_ply(tmp_path, fmt, after):
    path = tmp_path / "a.ply"
    whole = _ply(fmt, after=after)
    last_line = whole.rindex(b"\n", 0, len(whole) - 1) + 1
    for end in (-2, -5, last_line):  # inside the last value, through it, and (ASCII) at the end of a line
        path.write_bytes(whole[:end])
        _refused(path, "truncated|values|columns")


@pytest.mark.parametrize("fmt", list(FORMATS))
def test_data_after_the_last_element(tmp_path, fmt):
    path = tmp_path / "a.ply"
    path.write_bytes(_ply(fmt, after="faces") + (b"3 0 1 2\n" if fmt == "ascii" else b"\x00"))
    _refused(path, "after the last element 'face'")


def test_ascii_ply_may_end_with_whitespace(tmp_path):
    path = tmp_path / "a.ply"
    path.write_bytes(_ply("ascii", after="faces") + b"\n  \n")
    np.testing.assert_array_equal(read_scan(path), POINTS)


@pytest.mark.parametrize("fmt", ["binary_little_endian", "binary_big_endian"])
def test_binary_faces_of_mixed_lengths_are_skipped_item_by_item(tmp_path, fmt):
    """Triangles then a quad: not the uniform layout the first face suggests."""
    order = FORMATS[fmt]
    header = _ply(fmt).split(b"end_header\n")[0] + b"element face 3\nproperty list uchar int vertex_indices\n"
    header += b"property uchar flag\nend_header\n"
    faces = b"".join(
        np.array([len(v)], "u1").tobytes() + np.array(v, order + "i4").tobytes() + b"\x01"
        for v in ([0, 1, 2], [2, 1, 0], [0, 1, 2, 0])
    )
    vertices = _ply(fmt).split(b"end_header\n")[1]
    path = tmp_path / "a.ply"
    path.write_bytes(header + vertices + faces)
    np.testing.assert_array_equal(read_scan(path), POINTS)
    path.write_bytes(header + vertices + faces[:-1])
    _refused(path, "truncated")
    path.write_bytes(header.replace(b"face 3", b"face 2") + vertices + faces)
    _refused(path, "bytes after the last element 'face'")


@pytest.mark.parametrize("fmt", list(FORMATS))
def test_list_element_before_the_vertices(tmp_path, fmt):
    path = tmp_path / "a.ply"
    order = FORMATS[fmt]
    before = b"element camera 2\nproperty list uchar double matrix\n"
    data = b"2 1.5 2.5\n0\n" if order is None else b"\x02" + np.array([1.5, 2.5], order + "f8").tobytes() + b"\x00"
    header, vertices = _ply(fmt).split(b"end_header\n")
    path.write_bytes(header.replace(b"element vertex", before + b"element vertex") + b"end_header\n" + data + vertices)
    np.testing.assert_array_equal(read_scan(path), POINTS)


@pytest.mark.parametrize(
    "name",
    [
        "char",
        "uchar",
        "short",
        "ushort",
        "int",
        "uint",
        "float",
        "double",
        "int8",
        "uint8",
        "int16",
        "uint16",
        "int32",
        "uint32",
        "float32",
        "float64",
    ],
)
@pytest.mark.parametrize("fmt", list(FORMATS))
def test_every_ply_scalar_type(tmp_path, fmt, name):
    points = np.array([[0, 1, 2], [3, 4, 5], [6, 7, 120]])
    header = (
        f"ply\nformat {fmt} 1.0\nelement vertex 3\nproperty {name} nx\nproperty {name} z\nproperty {name} y\n"
        f"property {name} x\nend_header\n"
    ).encode()
    if fmt == "ascii":
        data = "".join(f"9 {z} {y} {x}\n" for x, y, z in points).encode()
    else:
        data = np.column_stack([np.full(3, 9), points[:, ::-1]]).astype(FORMATS[fmt] + scans._PLY_TYPES[name]).tobytes()
    path = tmp_path / "a.ply"
    path.write_bytes(header + data)
    np.testing.assert_array_equal(read_scan(path), points)


def test_extra_vertex_properties_and_utf8_comments(tmp_path):
    path = tmp_path / "a.ply"
    path.write_bytes(
        "ply\nformat ascii 1.0\ncomment made by Müller\nelement vertex 1\nproperty float nx\n"
        "property float ny\nproperty float nz\nproperty float x\nproperty float y\nproperty float z\n"
        "property float intensity\nend_header\n0 0 1 4 5 6 0.5\n".encode()
    )
    np.testing.assert_array_equal(read_scan(path), [[4.0, 5.0, 6.0]])


@pytest.mark.parametrize(
    ("header", "match"),
    [
        ("format ascii 1.0\nelement vertex -3\n", r"count '-3', not a non-negative integer"),
        ("format ascii 1.0\nelement vertex 2.5\n", r"count '2.5', not a non-negative integer"),
        ("format ascii 1.0\nelement vertex 3\nproperty half w\n", "unknown PLY type 'half'"),
        ("format ascii 1.0\nproperty float w\nelement vertex 3\n", "a property before any element"),
        ("element vertex 3\n", "no format line"),
        ("format binary_middle_endian 1.0\nelement vertex 3\n", "unsupported PLY format 'binary_middle_endian'"),
        ("format ascii 1.0\nelement vertex 3\nproperty list uchar int w\n", "list properties in the vertex"),
        ("format ascii 1.0\nelement vertex 3\nproperty list float int w\n", "non-integer length type"),
        ("format ascii 1.0\nelement vertex 3\nproperty float x\n", "a second property 'x'"),
        ("format ascii 1.0\nelement vertex 3\nelement vertex 3\n", "a second element named 'vertex'"),
        ("format ascii 1.0\nelement vertex 3\nvertices follow\n", "not a PLY header line"),
        ("format ascii 1.0\nelement vertex 3\n\xff\xfe\x00garbage\n", "header line 4 is not ASCII"),
    ],
)
def test_ply_header_errors(tmp_path, header, match):
    path = tmp_path / "a.ply"
    path.write_bytes(
        b"ply\n" + header.encode("latin-1") + b"property float x\nproperty float y\nproperty float z\n"
        b"end_header\n0 0 0\n1 1 1\n2 2 2\n"
    )
    _refused(path, match)


def test_ply_without_end_header_or_vertices(tmp_path):
    path = tmp_path / "a.ply"
    path.write_bytes(b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n")
    _refused(path, "no end_header")
    path.write_bytes(b"ply\nformat ascii 1.0\nelement face 1\nproperty list uchar int v\nend_header\n3 0 1 2\n")
    _refused(path, r"no vertex element \(elements: face\)")


def test_ascii_ply_values_that_are_not_numbers(tmp_path):
    path = tmp_path / "a.ply"
    path.write_bytes(_ply("ascii").replace(b"3.25", b"x.25"))
    _refused(path, "vertex data .from line 9.: could not convert string 'x.25'")
    path.write_bytes(_ply("ascii", after="faces").replace(b"\n3 0 1 2", b"\nthree 0 1 2"))
    _refused(path, "list 'vertex_indices' of element 'face' has length 'three'")


# --- PCD ----------------------------------------------------------------------------------------------------


def _pcd(tmp_path, name: str = "a.pcd", normals: bool = False, **options) -> bytes:
    import open3d as o3d

    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(POINTS))
    if normals:
        cloud.normals = o3d.utility.Vector3dVector(np.eye(3))
    o3d.io.write_point_cloud(str(tmp_path / name), cloud, **options)
    return (tmp_path / name).read_bytes()


PCD_KINDS = {"ascii": {"write_ascii": True}, "binary": {}, "binary_compressed": {"compressed": True}}


@pytest.mark.parametrize("normals", [False, True])
@pytest.mark.parametrize("kind", list(PCD_KINDS))
def test_pcd_as_open3d_writes_it(tmp_path, kind, normals):
    written = _pcd(tmp_path, normals=normals, **PCD_KINDS[kind])
    assert f"DATA {kind}\n".encode() in written and (b"normal_x" in written) == normals
    np.testing.assert_array_equal(read_scan(tmp_path / "a.pcd"), POINTS)  # the values are exact in float32


def _pcd_parts(tmp_path, kind: str) -> tuple[bytes, bytes]:
    written = _pcd(tmp_path, **PCD_KINDS[kind])
    split = written.index(b"\nDATA") + len(f"\nDATA {kind}\n")
    return written[:split], written[split:]


@pytest.mark.parametrize("kind", list(PCD_KINDS))
def test_truncated_or_overlong_pcd(tmp_path, kind):
    header, data = _pcd_parts(tmp_path, kind)
    path = tmp_path / "b.pcd"
    path.write_bytes(
        header + data[: data.rindex(b"\n", 0, len(data) - 1) + 1] if kind == "ascii" else header + data[:-1]
    )
    _refused(path, "truncated|bytes")
    path.write_bytes(header + data + (b"1 2 3\n" if kind == "ascii" else b"\x00"))
    _refused(path, "after the 3 points|bytes")


def test_pcd_messages(tmp_path):
    header, data = _pcd_parts(tmp_path, "ascii")
    path = tmp_path / "b.pcd"
    path.write_bytes(header + data.split(b"\n", 1)[1])
    _refused(path, "truncated: POINTS is 3, the file has 2 data lines")
    path.write_bytes(header.replace(b"DATA ascii\n", b""))
    _refused(path, "no DATA line")
    path.write_bytes(header + data.replace(b"3.25 4 5.5", b"3.25 4"))
    _refused(path, "ASCII PCD data")
    header, data = _pcd_parts(tmp_path, "binary")
    path.write_bytes(header + data[:-4])
    _refused(path, "binary PCD data is 32 bytes; POINTS 3 of 12 bytes need exactly 36")


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        (b"WIDTH 3", b"WIDTH 2", "WIDTH x HEIGHT = 2 x 1 is not POINTS = 3"),
        (b"FIELDS x y z", b"FIELDS x y w", "do not have x, y and z once each"),
        (b"SIZE 4 4 4", b"SIZE 4 4", "must list the same number of fields"),
        (b"TYPE F F F", b"TYPE F F H", "are not all valid"),
        (b"SIZE 4 4 4", b"SIZE 4 4 2", "are not all valid"),
        (b"POINTS 3", b"POINTS -3", "POINTS must be one non-negative integer"),
        (b"VIEWPOINT 0 0 0 1 0 0 0", b"VIEWPOINT 0 0 0", "VIEWPOINT needs 7 numbers"),
        (b"DATA binary", b"DATA binary_lzma", "is not ascii, binary or binary_compressed"),
        (b"DATA binary", b"data binary", "not a PCD header line"),
        (b"VERSION 0.7", b"VERSION 0.7\nWIDTH 3", "a second"),
        (b"VERSION 0.7", b"VERSION \xe90.7", "not ASCII"),
    ],
)
def test_pcd_header_errors(tmp_path, old, new, match):
    written = _pcd(tmp_path)
    assert old in written
    path = tmp_path / "b.pcd"
    path.write_bytes(written.replace(old, new, 1))
    _refused(path, match)


def test_binary_pcd_with_padding_fields_and_counts(tmp_path):
    """PCL pads records with fields all named '_' and stores arrays as fields with a COUNT."""
    record = np.dtype([("_", "<u1", (3,)), ("x", "<f8"), ("y", "<f4"), ("__", "<u2", (2,)), ("z", "<i4")])
    table = np.zeros(2, record)
    table["x"], table["y"], table["z"] = [1.5, -2], [3, 4], [5, -6]
    header = (
        b"FIELDS _ x y _ z\nSIZE 1 8 4 2 4\nTYPE U F F U I\nCOUNT 3 1 1 2 1\nWIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA binary\n"
    )
    path = tmp_path / "a.pcd"
    path.write_bytes(header + table.tobytes())
    np.testing.assert_array_equal(read_scan(path), [[1.5, 3, 5], [-2, 4, -6]])
    path.write_bytes(header.replace(b"DATA binary", b"DATA ascii") + b"0 0 0 1.5 3 0 0 5\n0 0 0 -2 4 0 0 -6\n")
    np.testing.assert_array_equal(read_scan(path), [[1.5, 3, 5], [-2, 4, -6]])


def test_compressed_pcd_sizes_are_checked(tmp_path):
    header, data = _pcd_parts(tmp_path, "binary_compressed")
    compressed, uncompressed = np.frombuffer(data[:8], "<u4")
    assert compressed == len(data) - 8 and uncompressed == 36
    path = tmp_path / "b.pcd"
    path.write_bytes(header + data[:-3])
    _refused(path, f"says {compressed} compressed bytes holding 36; the file has {compressed - 3} after the prefix")
    two = header.replace(b"WIDTH 3", b"WIDTH 2").replace(b"POINTS 3", b"POINTS 2")
    path.write_bytes(two + data)
    _refused(path, "and POINTS x record size is 24")
    path.write_bytes(header + data[:4])
    _refused(path, "shorter than its size prefix")
    # Sizes that agree around data that is not LZF: a back reference into nothing.
    path.write_bytes(header + np.array([2, 36], "<u4").tobytes() + b"\xe0\x05")
    _refused(path, "not LZF: the data ends inside a back reference")
    path.write_bytes(header + np.array([3, 36], "<u4").tobytes() + b"\x20\x05\x00")
    _refused(path, "not LZF: a back reference points before the start")


def test_lzf_overlapping_back_references():
    # "ab" as a literal, then a back reference of length 6 at distance 2: "ababab" + "ab".
    assert scans._lzf_decompress(memoryview(b"\x01ab\x80\x01"), 100) == b"abababab"


# --- KITTI .bin, .npy, paths ---------------------------------------------------------------------------------


def test_kitti_bin_must_be_whole_float32_records(tmp_path):
    path = tmp_path / "a.bin"
    path.write_bytes(np.column_stack([POINTS, np.ones(3)]).astype(np.float32).tobytes() + b"\x00")
    _refused(path, "49 bytes is not a whole number of 16-byte KITTI records")
    path.write_bytes(b"")
    _refused(path, "0 bytes is not a whole number")


@pytest.mark.parametrize(
    "values",
    [np.random.default_rng(1).standard_normal((100, 4)) * 20, np.array([[0, 1.5, -2, 1], [3.25, 4, 5.5, 1]])],
    ids=["random", "dyadic"],
)
def test_kitti_bin_written_as_float64_is_refused(tmp_path, values):
    path = tmp_path / "a.bin"
    values.astype(np.float64).tofile(path)
    _refused(path, "looks like float64 data")


def test_kitti_bin_of_garbage_is_refused_without_a_float64_hint(tmp_path):
    path = tmp_path / "a.bin"
    np.full(8, np.nan, np.float32).tofile(path)
    error = _refused(path, "NaN or infinite")
    assert "float64" not in str(error)


def test_npy_columns_beyond_xyz_are_ignored(tmp_path):
    np.save(tmp_path / "a.npy", np.column_stack([POINTS, np.ones(3)]))
    np.testing.assert_array_equal(read_scan(tmp_path / "a.npy"), POINTS)
    np.save(tmp_path / "b.npy", np.arange(6, dtype=np.int16).reshape(2, 3))
    assert read_scan(tmp_path / "b.npy").dtype == np.float64


@pytest.mark.parametrize(
    ("array", "match"),
    [
        (np.ones((3, 3), bool), "holds bool values"),
        (np.ones((3, 3), complex), "holds complex128 values"),
        (np.zeros(3, [("x", "f4"), ("y", "f4"), ("z", "f4")]), "holds .* values"),
        (np.array(["1", "2", "3"]).reshape(1, 3), "holds <U1 values"),
        (np.ones((3, 2)), r"got shape \(3, 2\)"),
        (np.ones(3), r"got shape \(3,\)"),
        (np.ones((3, 3, 1)), r"got shape \(3, 3, 1\)"),
    ],
)
def test_npy_that_is_not_a_point_array(tmp_path, array, match):
    np.save(tmp_path / "a.npy", array)
    _refused(tmp_path / "a.npy", match)


def test_npy_that_is_a_pickle_an_npz_or_corrupt(tmp_path):
    path = tmp_path / "a.npy"
    np.save(path, np.array([[1, 2, 3]], object), allow_pickle=True)
    _refused(path, "not a readable .npy array of numbers: .*pickle")
    np.savez(tmp_path / "b.npz", points=POINTS)
    (tmp_path / "b.npz").rename(path)
    _refused(path, r"an .npz archive \(arrays: points\)")
    np.save(path, POINTS)
    path.write_bytes(path.read_bytes()[:-8])
    _refused(path, "not a readable .npy array")
    path.write_bytes(b"PK\x03\x04 not really a zip")
    _refused(path, "not a readable .npy array")
    path.write_bytes(b"\x00" * 40)
    _refused(path, "not a readable .npy array")


def test_directories_and_missing_files(tmp_path):
    (tmp_path / "scan.ply").mkdir()
    _refused(tmp_path / "scan.ply", "is a directory, not a scan file")
    with pytest.raises(FileNotFoundError, match="no scan at"):
        read_scan(tmp_path / "absent.pcd")


def test_real_scans_load_with_their_point_counts():
    """Point counts of every scan in the data folder, recorded before the readers were made strict."""
    root = datasets.data_dir()
    bunny = {
        "bun000": 40256,
        "bun045": 40097,
        "bun090": 30379,
        "bun180": 40251,
        "bun270": 31701,
        "bun315": 35336,
        "chin": 37738,
        "ear_back": 32193,
        "top2": 38298,
        "top3": 36023,
        "reconstruction/bun_zipper_res4": 453,
    }
    counts = {f"stanford_bunny/{name}.ply": count for name, count in bunny.items()}
    counts |= {
        "small_gicp/source.ply": 69792,
        "small_gicp/target.ply": 69088,
        "geotransformer_3dmatch_demo/src.npy": 15953,
        "geotransformer_3dmatch_demo/ref.npy": 18977,
    }
    if not all((root / name).is_file() for name in counts):
        pytest.skip(f"the scans are not all in {root}")
    assert {name: len(read_scan(root / name)) for name in counts} == counts


# --- dataset paths --------------------------------------------------------------------------------------------


@pytest.fixture
def fake_bunny(tmp_path):
    """A bunny folder of tiny scans with the real bun.conf's layout."""
    folder = tmp_path / "stanford_bunny"
    folder.mkdir()
    (tmp_path / "outside").mkdir()
    lines = ["bmesh bun000.ply 0 0 0 0 0 0 1", "bmesh bun045.ply 0.1 0 0 0 0 0 1"]
    lines += [f"bmesh {name} 0 0 0 0 0 0 1" for name in datasets.BUNNY.files if name.endswith(".ply")][2:]
    (folder / "bun.conf").write_text("\n".join(lines) + "\n")
    for name in datasets.BUNNY.files[1:]:
        (folder / name).write_bytes(_ply("ascii"))
    (tmp_path / "outside" / "y.ply").write_bytes(_ply("ascii"))
    return tmp_path


def test_fake_bunny_pair_loads(fake_bunny):
    pair = datasets.bunny_pair(fake_bunny, "bun000", "bun045")
    np.testing.assert_array_equal(pair.source, POINTS)
    np.testing.assert_allclose(pair.T_target_source[:3, 3], [0.1, 0, 0])


@pytest.mark.parametrize("name", ["../../outside/y", "../outside/y", "/etc/passwd", "sub/bun000", "..", "", "a\\b"])
def test_bunny_pair_names_cannot_be_paths(fake_bunny, name):
    with pytest.raises(datasets.DatasetError, match=r"bunny pair .*is not a scan name; write pairs of plain names"):
        datasets.bunny_pair(fake_bunny, name, "bun000")
    with pytest.raises(datasets.DatasetError, match=re.escape(f"bunny pair {'bun000<-' + name!r}")):
        datasets.bunny_pair(fake_bunny, "bun000", name)


def test_unknown_bunny_scan_lists_the_available_ones(fake_bunny):
    with pytest.raises(datasets.DatasetError, match=r"no scan 'bun999' in .*bun.conf; available: bun000, bun045"):
        datasets.bunny_pair(fake_bunny, "bun000", "bun999")


def test_bunny_scan_in_bun_conf_but_not_on_disk(fake_bunny):
    folder = fake_bunny / "stanford_bunny"
    (folder / "bun.conf").write_text((folder / "bun.conf").read_text() + "bmesh ear_back.ply 0 0 0 0 0 0 1\n")
    with pytest.raises(datasets.MissingDataError, match=r"missing ear_back\.ply"):
        datasets.bunny_pair(fake_bunny, "bun000", "ear_back")
