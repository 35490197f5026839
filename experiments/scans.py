"""Reading scans: PLY (ASCII and binary, any extra elements), PCD (through open3d), NPY and KITTI .bin."""

from pathlib import Path

import numpy as np

_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2", "ushort": "u2",
    "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4", "float": "f4", "float32": "f4",
    "double": "f8", "float64": "f8",
}  # fmt: skip


class ScanFormatError(ValueError):
    """A scan file is not in a format this reader understands; the message says what it found."""


def _ply_header(stream) -> tuple[str, list[tuple[str, int, list[tuple[str, ...]]]]]:
    if stream.readline().strip() != b"ply":
        raise ScanFormatError("not a PLY file (no 'ply' magic line)")
    fmt, elements = None, []
    for raw in iter(stream.readline, b""):
        words = raw.decode("ascii", "replace").split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        if words[0] == "format":
            fmt = words[1]
        elif words[0] == "element":
            elements.append((words[1], int(words[2]), []))
        elif words[0] == "property":
            elements[-1][2].append(tuple(words[1:]))
        elif words[0] == "end_header":
            if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
                raise ScanFormatError(f"unsupported PLY format {fmt!r}")
            return fmt, elements
    raise ScanFormatError("PLY header has no end_header line")


def read_ply(path: Path) -> np.ndarray:
    """The x, y, z of the vertex element (N, 3), float64. Elements after the vertices (the Stanford scans'
    range_grid, faces) are not read; elements before them are skipped."""
    with open(path, "rb") as stream:
        fmt, elements = _ply_header(stream)
        names = [e[0] for e in elements]
        if "vertex" not in names:
            raise ScanFormatError(f"{path}: no vertex element")
        for _, count, properties in elements[: names.index("vertex")]:
            _skip_element(stream, fmt, count, properties, path)
        _, count, properties = elements[names.index("vertex")]
        if any(p[0] == "list" for p in properties):
            raise ScanFormatError(f"{path}: list properties in the vertex element are not supported")
        fields = [p[1] for p in properties]
        missing = {"x", "y", "z"} - set(fields)
        if missing:
            raise ScanFormatError(f"{path}: vertex element lacks {sorted(missing)}")
        if fmt == "ascii":
            rows = np.loadtxt(stream, max_rows=count, ndmin=2)
            if len(rows) != count:
                raise ScanFormatError(f"{path}: {count} vertices declared, {len(rows)} found")
            return rows[:, [fields.index(c) for c in "xyz"]].astype(np.float64)
        order = "<" if fmt == "binary_little_endian" else ">"
        dtype = np.dtype([(p[1], order + _PLY_TYPES[p[0]]) for p in properties])
        data = np.fromfile(stream, dtype=dtype, count=count)
        if len(data) != count:
            raise ScanFormatError(f"{path}: {count} vertices declared, {len(data)} found")
        return np.column_stack([data[c] for c in "xyz"]).astype(np.float64)


def _skip_element(stream, fmt: str, count: int, properties, path: Path) -> None:
    if fmt == "ascii":
        for _ in range(count):
            stream.readline()
        return
    if any(p[0] == "list" for p in properties):
        raise ScanFormatError(f"{path}: cannot skip a binary list element before the vertices")
    size = sum(np.dtype(_PLY_TYPES[p[0]]).itemsize for p in properties)
    stream.seek(count * size, 1)


def read_scan(path: Path | str) -> np.ndarray:
    """Points (N, 3) float64 from .ply, .pcd (open3d), .npy, or .bin (KITTI: float32 x, y, z, intensity, as
    kiss-icp's KITTI dataloader reads it)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no scan at {path}")
    suffix = path.suffix.lower()
    if suffix == ".ply":
        return read_ply(path)
    if suffix == ".npy":
        points = np.load(path)
        if points.ndim != 2 or points.shape[1] < 3:
            raise ScanFormatError(f"{path}: expected an (N, 3) array, got shape {points.shape}")
        return np.asarray(points[:, :3], dtype=np.float64)
    if suffix == ".bin":
        raw = np.fromfile(path, dtype=np.float32)
        if raw.size % 4:
            raise ScanFormatError(f"{path}: a KITTI .bin holds float32 quadruples; {raw.size} values is not")
        return raw.reshape(-1, 4)[:, :3].astype(np.float64)
    if suffix == ".pcd":
        import open3d as o3d

        return np.asarray(o3d.io.read_point_cloud(str(path)).points, dtype=np.float64)
    raise ScanFormatError(f"{path}: unknown scan format {suffix!r} (use .ply, .pcd, .npy or .bin)")
