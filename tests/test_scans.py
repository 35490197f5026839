"""Scan readers and the datasets' ground-truth conventions."""

import os

import numpy as np
import pytest
from scipy.spatial import cKDTree

from estimators.geometry import apply, homogeneous
from experiments import datasets
from experiments.cli import main
from experiments.scans import ScanFormatError, read_scan

POINTS = np.array([[0.0, 1.5, -2.0], [3.25, 4.0, 5.5], [-1.0, -2.0, 0.125]])


def _header(fmt: str, before: str = "", after: str = "") -> bytes:
    return (f"ply\nformat {fmt} 1.0\ncomment test\n{before}element vertex 3\nproperty float x\nproperty float y\n"
            f"property float z\nproperty uchar intensity\n{after}end_header\n").encode()  # fmt: skip


def test_ascii_ply_with_an_extra_element_after_the_vertices(tmp_path):
    path = tmp_path / "a.ply"
    rows = "".join(f"{x} {y} {z} 7\n" for x, y, z in POINTS)
    path.write_bytes(_header("ascii", after="element range_grid 2\nproperty list uchar int vertex_indices\n")
                     + rows.encode() + b"1 0\n0\n")  # fmt: skip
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
    assert main(["run", config, "--out", str(tmp_path / "out"), "--data-dir", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert "skipped icp_bunny" in err and "stanford_bunny" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()
