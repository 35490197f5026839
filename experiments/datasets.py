"""The real scan pairs with ground truth, and where to find them (`--data-dir`, RIGIDBENCH_DATA, ../shared/data).

Each dataset names its files and its source, so a missing one is reported with what is missing and where to
get it rather than a traceback.
"""

import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from rigidbench.estimators.geometry import homogeneous, nearest_rigid

from .scans import read_scan

ENVIRONMENT_VARIABLE = "RIGIDBENCH_DATA"
BESIDE_THE_PROJECT = Path(__file__).resolve().parents[2] / "shared" / "data"


class MissingDataError(FileNotFoundError):
    """A dataset's files are not in the data directory; the message says which and where to get them."""


class DatasetError(ValueError):
    """A request the dataset cannot answer, such as a scan it does not have; the message says what it does have."""


def data_dir(explicit: Path | str | None = None) -> Path:
    """The data directory: the explicit one, else $RIGIDBENCH_DATA, else ../shared/data beside the project."""
    if explicit is not None:
        return Path(explicit)
    if os.environ.get(ENVIRONMENT_VARIABLE):
        return Path(os.environ[ENVIRONMENT_VARIABLE])
    return BESIDE_THE_PROJECT


@dataclass(frozen=True)
class ScanPair:
    name: str
    source: np.ndarray  # (N, 3), the scan to move
    target: np.ndarray  # (M, 3)
    T_target_source: np.ndarray  # ground truth: target ~ T source


@dataclass(frozen=True)
class Dataset:
    name: str
    folder: str
    files: tuple[str, ...]
    source: str  # where to get it

    def require(self, root: Path) -> Path:
        folder = root / self.folder
        missing = [f for f in self.files if not (folder / f).is_file()]
        if missing:
            raise MissingDataError(
                f"dataset {self.name!r} is missing {', '.join(missing)} in {folder}. Get it from {self.source}, "
                f"and point --data-dir or ${ENVIRONMENT_VARIABLE} at the folder that holds {self.folder}/"
            )
        return folder


BUNNY = Dataset(
    "stanford-bunny",
    "stanford_bunny",
    (
        "bun.conf",
        "bun000.ply",
        "bun045.ply",
        "bun090.ply",
        "bun180.ply",
        "bun270.ply",
        "bun315.ply",
        "chin.ply",
        "top2.ply",
        "top3.ply",
    ),
    "the Stanford 3D Scanning Repository, http://graphics.stanford.edu/data/3Dscanrep/ (bunny range scans)",
)
LIDAR = Dataset(
    "small-gicp",
    "small_gicp",
    ("source.ply", "target.ply", "T_target_source.txt"),
    "the small_gicp project's test data, https://github.com/koide3/small_gicp (data/source.ply, target.ply)",
)
THREEDMATCH = Dataset(
    "3dmatch-demo",
    "geotransformer_3dmatch_demo",
    ("src.npy", "ref.npy", "gt.npy"),
    "the GeoTransformer demo data, https://github.com/qinzheng93/GeoTransformer (data/demo)",
)
TRAJECTORIES = Dataset(
    "trajectories",
    "trajectories",
    (
        "KITTI_00_gt.txt",
        "KITTI_00_gt_times.txt",
        "KITTI_00_ORB.txt",
        "KITTI_00_SPTAM.txt",
        "fr2_desk_groundtruth.txt",
        "fr2_desk_ORB.txt",
        "fr2_desk_ORB_kf_mono.txt",
        "freiburg1_xyz-groundtruth.txt",
        "freiburg1_xyz-rgbdslam.txt",
        "freiburg1_xyz-ORB_kf_mono.txt",
        "res_files/orb_ape.zip",
        "res_files/sptam_ape.zip",
    ),
    "the evo project's test data, https://github.com/MichaelGrupp/evo (test/data, commit 26d0953)",
)


DATASETS = {dataset.name: dataset for dataset in (BUNNY, LIDAR, THREEDMATCH, TRAJECTORIES)}
"""The measured datasets by the name a config gives them."""


def absent(names: Iterable[str], root: Path) -> list[str]:
    """Why each of the datasets `names` cannot be read from `root`, empty when all of them can."""
    reasons = []
    for name in names:
        try:
            DATASETS[name].require(root)
        except MissingDataError as error:
            reasons.append(str(error))
    return reasons


def bunny_poses(folder: Path) -> dict[str, np.ndarray]:
    """Scan-to-world transforms from bun.conf. The convention is a trap: p_world = R(q)^T p + t, i.e. the
    conjugate of the quaternion as written (qx qy qz qw), then t (see the data README)."""
    poses = {}
    for line in (folder / "bun.conf").read_text().splitlines():
        words = line.split()
        if words and words[0] == "bmesh":
            t, q = np.array(words[2:5], float), np.array(words[5:9], float)
            poses[Path(words[1]).stem] = homogeneous(Rotation.from_quat(q).as_matrix().T, t)
    return poses


def bunny_pair(root: Path, target: str, source: str) -> ScanPair:
    """The bunny scans `target` and `source`, plain names from bun.conf such as "bun000" (never paths: a pair name
    cannot reach outside the dataset folder), with their relative ground truth."""
    folder = BUNNY.require(root)
    poses = bunny_poses(folder)
    pair = f"{target}<-{source}"
    for name in (target, source):
        if Path(name).name != name or name in ("", ".", "..") or "\\" in name:
            raise DatasetError(
                f"bunny pair {pair!r}: {name!r} is not a scan name; write pairs of plain names from "
                f"bun.conf, such as 'bun000<-bun045'"
            )
        if name not in poses:
            raise DatasetError(
                f"bunny pair {pair!r}: no scan {name!r} in {folder / 'bun.conf'}; available: {', '.join(sorted(poses))}"
            )
        if not (folder / f"{name}.ply").is_file():
            raise MissingDataError(
                f"dataset {BUNNY.name!r} is missing {name}.ply in {folder}. Get it from {BUNNY.source}"
            )
    return ScanPair(
        pair,
        read_scan(folder / f"{source}.ply"),
        read_scan(folder / f"{target}.ply"),
        np.linalg.inv(poses[target]) @ poses[source],
    )


def lidar_pair(root: Path) -> ScanPair:
    """The small_gicp pair, without its (0, 0, 0) no-return markers."""
    folder = LIDAR.require(root)

    def returns(points: np.ndarray) -> np.ndarray:
        return points[np.any(points != 0, axis=1)]

    return ScanPair(
        "lidar",
        returns(read_scan(folder / "source.ply")),
        returns(read_scan(folder / "target.ply")),
        nearest_rigid(np.loadtxt(folder / "T_target_source.txt")),
    )


def threedmatch_pair(root: Path) -> ScanPair:
    """The 3DMatch demo pair: ref = gt @ src."""
    folder = THREEDMATCH.require(root)
    return ScanPair(
        "3dmatch",
        read_scan(folder / "src.npy"),
        read_scan(folder / "ref.npy"),
        nearest_rigid(np.load(folder / "gt.npy")),
    )
