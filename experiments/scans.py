"""Reading scans: PLY (ASCII and binary, any elements), PCD (ascii, binary, binary_compressed), NPY and KITTI .bin.

Each reader checks the data against what the file declares and raises ScanFormatError, naming the file, for anything
it cannot read exactly: counts that do not match the data, a truncated file, data after the end, a type it does not
know. A scan is never returned with points dropped, invented or misread.
"""

import struct
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

_PLY_TYPES = {
    "char": "i1",
    "int8": "i1",
    "uchar": "u1",
    "uint8": "u1",
    "short": "i2",
    "int16": "i2",
    "ushort": "u2",
    "uint16": "u2",
    "int": "i4",
    "int32": "i4",
    "uint": "u4",
    "uint32": "u4",
    "float": "f4",
    "float32": "f4",
    "double": "f8",
    "float64": "f8",
}
_PLY_FORMATS = {"ascii": None, "binary_little_endian": "<", "binary_big_endian": ">"}


class ScanFormatError(ValueError):
    """A scan file is not in a format this reader understands; the message names the file and says what it found."""


@dataclass(frozen=True)
class _Property:
    name: str
    type: str  # numpy type code, "f4"; for a list, the type of its items
    count_type: str | None = None  # for a list, the numpy type of its length

    @property
    def is_list(self) -> bool:
        return self.count_type is not None


@dataclass(frozen=True)
class _Element:
    name: str
    count: int
    properties: list[_Property]

    def has_lists(self) -> bool:
        return any(p.is_list for p in self.properties)


def _ply_type(path: Path, line: int, word: str) -> str:
    if word not in _PLY_TYPES:
        raise ScanFormatError(f"{path}: header line {line}: unknown PLY type {word!r} (known: {', '.join(_PLY_TYPES)})")
    return _PLY_TYPES[word]


def _ply_header(stream, path: Path) -> tuple[str, list[_Element], int]:
    """The format, the elements and the number of header lines, with the stream left at the first data byte."""
    if stream.readline().rstrip(b"\r\n") != b"ply":
        raise ScanFormatError(f"{path}: not a PLY file (no 'ply' magic line)")
    fmt, elements, line = None, [], 1
    for raw in iter(stream.readline, b""):
        line += 1
        # A comment may hold any text (tools write UTF-8 names into them); every other line must be ASCII.
        if raw.split()[:1] in ([b"comment"], [b"obj_info"]):
            continue
        try:
            words = raw.decode("ascii").split()
        except UnicodeDecodeError:
            raise ScanFormatError(f"{path}: header line {line} is not ASCII text: {raw[:40]!r}") from None
        keyword = words[0] if words else ""
        if keyword == "format" and len(words) == 3:
            if fmt is not None:
                raise ScanFormatError(f"{path}: header line {line}: a second format line")
            if words[1] not in _PLY_FORMATS:
                raise ScanFormatError(f"{path}: unsupported PLY format {words[1]!r} (known: {', '.join(_PLY_FORMATS)})")
            fmt = words[1]
        elif keyword == "element" and len(words) == 3:
            if not words[2].isdigit():
                raise ScanFormatError(
                    f"{path}: header line {line}: element {words[1]!r} has count {words[2]!r}, "
                    f"not a non-negative integer"
                )
            if words[1] in (e.name for e in elements):
                raise ScanFormatError(f"{path}: header line {line}: a second element named {words[1]!r}")
            elements.append(_Element(words[1], int(words[2]), []))
        elif keyword == "property" and len(words) in (3, 5):
            if not elements:
                raise ScanFormatError(f"{path}: header line {line}: a property before any element")
            if (words[1] == "list") != (len(words) == 5):
                raise ScanFormatError(f"{path}: header line {line}: malformed property {' '.join(words)!r}")
            prop = (
                _Property(words[4], _ply_type(path, line, words[3]), _ply_type(path, line, words[2]))
                if len(words) == 5
                else _Property(words[2], _ply_type(path, line, words[1]))
            )
            if prop.is_list and prop.count_type[0] not in "iu":
                raise ScanFormatError(f"{path}: header line {line}: list {prop.name!r} has a non-integer length type")
            if prop.name in (p.name for p in elements[-1].properties):
                raise ScanFormatError(
                    f"{path}: header line {line}: a second property {prop.name!r} in element {elements[-1].name!r}"
                )
            elements[-1].properties.append(prop)
        elif keyword == "end_header" and len(words) == 1:
            if fmt is None:
                raise ScanFormatError(f"{path}: PLY header has no format line")
            return fmt, elements, line
        else:
            raise ScanFormatError(f"{path}: header line {line} is not a PLY header line: {raw[:80]!r}")
    raise ScanFormatError(f"{path}: PLY header has no end_header line")


def read_ply(path: Path) -> np.ndarray:
    """The x, y, z of the vertex element (N, 3), float64. Every element is read or skipped to the end of the file, so
    that the declared counts are checked against the data: after the last element only whitespace (ASCII) or nothing
    (binary) may follow."""
    with open(path, "rb") as stream:
        fmt, elements, header_lines = _ply_header(stream, path)
        body = stream.read()
    vertex = next((e for e in elements if e.name == "vertex"), None)
    if vertex is None:
        raise ScanFormatError(f"{path}: no vertex element (elements: {', '.join(e.name for e in elements) or 'none'})")
    if vertex.has_lists():
        raise ScanFormatError(f"{path}: list properties in the vertex element are not supported")
    fields = [p.name for p in vertex.properties]
    missing = [c for c in "xyz" if c not in fields]
    if missing:
        raise ScanFormatError(f"{path}: vertex element lacks {missing} (it has {fields})")
    if fmt == "ascii":
        return _ascii_ply(path, body, elements, header_lines)
    return _binary_ply(path, body, elements, _PLY_FORMATS[fmt])


def _ascii_ply(path: Path, body: bytes, elements: list[_Element], header_lines: int) -> np.ndarray:
    try:
        lines = body.decode("ascii").splitlines()  # \n, \r\n or \r
    except UnicodeDecodeError as error:
        raise ScanFormatError(f"{path}: ASCII PLY data has a non-ASCII byte at offset {error.start}") from None
    start = 0  # index in `lines` of the current element's first item: one item per line
    for element in elements:
        items = lines[start : start + element.count]
        if len(items) < element.count:
            raise ScanFormatError(
                f"{path}: truncated: element {element.name!r} declares {element.count} items, the "
                f"file ends after {len(items)}"
            )
        first_line = header_lines + start + 1
        if element.name == "vertex":
            vertices = _ascii_vertices(path, items, element, first_line)
        else:
            _check_ascii_items(path, items, element, first_line)
        start += element.count
    for k, rest in enumerate(lines[start:]):
        if rest.strip():
            raise ScanFormatError(
                f"{path}: data after the last element {elements[-1].name!r} at line "
                f"{header_lines + start + k + 1}: {rest[:60]!r}; the header's counts do not match "
                f"the data"
            )
    return vertices


def _ascii_vertices(path: Path, items: list[str], element: _Element, first_line: int) -> np.ndarray:
    fields = [p.name for p in element.properties]
    if not items:
        return np.zeros((0, 3))
    try:
        # Text is parsed straight to float64: a float32 property written as decimal text keeps its written digits.
        rows = np.loadtxt(items, comments=None, ndmin=2)
    except ValueError as error:
        raise ScanFormatError(f"{path}: vertex data (from line {first_line}): {error}") from None
    if rows.shape != (element.count, len(fields)):
        raise ScanFormatError(
            f"{path}: vertex data (from line {first_line}): expected {element.count} lines of "
            f"{len(fields)} values, found {rows.shape[0]} of {rows.shape[1]}"
        )
    return rows[:, [fields.index(c) for c in "xyz"]]


def _check_ascii_items(path: Path, items: list[str], element: _Element, first_line: int) -> None:
    """That each line holds one item of `element`: a value per scalar, and a length n then n values per list."""
    for k, item in enumerate(items):
        words, position = item.split(), 0
        for prop in element.properties:
            if prop.is_list:
                length = words[position] if position < len(words) else "nothing"
                if not length.isdigit():
                    raise ScanFormatError(
                        f"{path}: line {first_line + k}: list {prop.name!r} of element "
                        f"{element.name!r} has length {length!r}"
                    )
                position += int(length)
            position += 1
        if position != len(words):
            raise ScanFormatError(
                f"{path}: line {first_line + k}: element {element.name!r} needs {position} values "
                f"here, the line has {len(words)}"
            )


def _binary_ply(path: Path, body: bytes, elements: list[_Element], order: str) -> np.ndarray:
    position = 0
    for element in elements:
        if element.has_lists():
            position = _skip_list_element(path, body, position, element, order)
            continue
        dtype = np.dtype([(p.name, order + p.type) for p in element.properties])
        end = position + element.count * dtype.itemsize
        if end > len(body):
            raise ScanFormatError(
                f"{path}: truncated: element {element.name!r} declares {element.count} items of "
                f"{dtype.itemsize} bytes, {len(body) - position} bytes are left"
            )
        if element.name == "vertex":
            data = np.frombuffer(body, dtype, element.count, position)
            vertices = np.column_stack([data[c] for c in "xyz"]).astype(np.float64)
        position = end
    if position != len(body):
        raise ScanFormatError(
            f"{path}: {len(body) - position} bytes after the last element {elements[-1].name!r}; "
            f"the header's counts do not match the data"
        )
    return vertices


def _skip_list_element(path: Path, body: bytes, position: int, element: _Element, order: str) -> int:
    """The position after `element`, which has list properties. First on the guess that every item's lists are as long
    as the first item's (a triangle mesh's faces), checked on all items at once; else item by item."""
    if element.count == 0:
        return position
    layout = [
        (struct.Struct(order + np.dtype(p.count_type or p.type).char), np.dtype(p.type).itemsize, p.is_list)
        for p in element.properties
    ]
    _, lengths = _list_item(path, body, position, element, layout)
    fields, length_fields, first_lengths = [], [], iter(lengths)
    for k, prop in enumerate(element.properties):
        if prop.is_list:
            length = next(first_lengths)
            fields += [(f"n{k}", order + prop.count_type), (f"v{k}", order + prop.type, (length,))]
            length_fields.append((f"n{k}", length))
        else:
            fields.append((f"v{k}", order + prop.type))
    uniform = np.dtype(fields)
    end = position + element.count * uniform.itemsize
    if end <= len(body):
        items = np.frombuffer(body, uniform, element.count, position)
        if all((items[name] == length).all() for name, length in length_fields):
            return end
    for _ in range(element.count):
        position, _ = _list_item(path, body, position, element, layout)
    return position


def _list_item(path: Path, body: bytes, position: int, element: _Element, layout) -> tuple[int, list[int]]:
    """The position after one item of a binary element with lists, and the item's list lengths."""
    lengths = []
    for (unpack, item_size, is_list), prop in zip(layout, element.properties, strict=True):
        if is_list and position + unpack.size <= len(body):
            (length,) = unpack.unpack_from(body, position)
            if length < 0:
                raise ScanFormatError(
                    f"{path}: list {prop.name!r} of element {element.name!r} has length {length} "
                    f"at byte {position} of the data"
                )
            lengths.append(length)
            position += length * item_size
        position += unpack.size
    if position > len(body):
        raise ScanFormatError(f"{path}: truncated: the data ends inside an item of element {element.name!r}")
    return position, lengths


_PCD_KEYWORDS = ("VERSION", "FIELDS", "SIZE", "TYPE", "COUNT", "WIDTH", "HEIGHT", "VIEWPOINT", "POINTS", "DATA")
_PCD_TYPES = {
    ("I", "1"): "i1",
    ("I", "2"): "i2",
    ("I", "4"): "i4",
    ("I", "8"): "i8",
    ("U", "1"): "u1",
    ("U", "2"): "u2",
    ("U", "4"): "u4",
    ("U", "8"): "u8",
    ("F", "4"): "f4",
    ("F", "8"): "f8",
}


def _pcd_header(stream, path: Path) -> dict[str, list[str]]:
    """The header's keyword lines, with the stream left at the first data byte (the line after DATA)."""
    header: dict[str, list[str]] = {}
    for line, raw in enumerate(iter(stream.readline, b""), 1):
        try:
            words = raw.decode("ascii").split()
        except UnicodeDecodeError:
            raise ScanFormatError(f"{path}: PCD header line {line} is not ASCII text: {raw[:40]!r}") from None
        if not words or words[0].startswith("#"):
            continue
        if words[0] not in _PCD_KEYWORDS or words[0] in header:
            what = "a second" if words[0] in header else "not a PCD header line:"
            raise ScanFormatError(f"{path}: PCD header line {line} is {what} {raw[:60]!r}")
        header[words[0]] = words[1:]
        if words[0] == "DATA":
            return header
    raise ScanFormatError(f"{path}: PCD header has no DATA line")


def _pcd_count(path: Path, header: dict[str, list[str]], keyword: str) -> int:
    words = header.get(keyword)
    if words is None or len(words) != 1 or not words[0].isdigit():
        raise ScanFormatError(f"{path}: PCD {keyword} must be one non-negative integer; found {words}")
    return int(words[0])


def read_pcd(path: Path) -> np.ndarray:
    """The x, y, z fields (N, 3), float64, of an ascii, binary or binary_compressed PCD (v0.7, as PCL and open3d
    write it). The data must hold exactly POINTS points, and WIDTH x HEIGHT must be POINTS."""
    with open(path, "rb") as stream:
        header = _pcd_header(stream, path)
        body = stream.read()
    fields = header.get("FIELDS", [])
    count_words = header.get("COUNT", ["1"] * len(fields))  # COUNT may be left out when every field has one value
    if not fields or not len(fields) == len(header.get("SIZE", [])) == len(header.get("TYPE", [])) == len(count_words):
        raise ScanFormatError(
            f"{path}: PCD FIELDS, SIZE, TYPE and COUNT must list the same number of fields; found "
            f"{ {k: header.get(k) for k in ('FIELDS', 'SIZE', 'TYPE', 'COUNT')} }"
        )
    types = [_PCD_TYPES.get(pair) for pair in zip(header["TYPE"], header["SIZE"], strict=True)]
    if None in types or not all(c.isdigit() and int(c) > 0 for c in count_words):
        raise ScanFormatError(
            f"{path}: PCD TYPE {header['TYPE']}, SIZE {header['SIZE']} and COUNT {count_words} "
            f"are not all valid (I, U: 1, 2, 4, 8 bytes; F: 4, 8; COUNT >= 1)"
        )
    counts = [int(c) for c in count_words]
    if any(fields.count(c) != 1 or counts[fields.index(c)] != 1 for c in "xyz"):
        raise ScanFormatError(f"{path}: PCD fields {fields} (counts {counts}) do not have x, y and z once each")
    width, height, points = (_pcd_count(path, header, k) for k in ("WIDTH", "HEIGHT", "POINTS"))
    if width * height != points:
        raise ScanFormatError(f"{path}: PCD WIDTH x HEIGHT = {width} x {height} is not POINTS = {points}")
    if "VIEWPOINT" in header and len(header["VIEWPOINT"]) != 7:
        raise ScanFormatError(f"{path}: PCD VIEWPOINT needs 7 numbers; found {header['VIEWPOINT']}")
    # Fields are renamed f0, f1, ...: PCL pads with several fields all named "_".
    record = np.dtype([(f"f{k}", "<" + t, (c,)) for k, (t, c) in enumerate(zip(types, counts, strict=True))])
    xyz = [f"f{fields.index(c)}" for c in "xyz"]
    data = header["DATA"]
    if data == ["ascii"]:
        columns = np.cumsum([0, *counts])[[fields.index(c) for c in "xyz"]]
        return _pcd_ascii(path, body, points, int(sum(counts)))[:, columns]
    if data == ["binary"]:
        if len(body) != points * record.itemsize:
            raise ScanFormatError(
                f"{path}: binary PCD data is {len(body)} bytes; POINTS {points} of {record.itemsize} "
                f"bytes need exactly {points * record.itemsize}"
            )
        table = np.frombuffer(body, record, points)
        return np.column_stack([table[name][:, 0] for name in xyz]).astype(np.float64)
    if data == ["binary_compressed"]:
        raw = _pcd_decompress(path, body, points * record.itemsize)
        # Compressed data is laid out field by field: all points' values of a field, then the next field's.
        starts = np.cumsum([0, *(record[k].itemsize for k in range(len(fields)))]) * points
        return np.column_stack(
            [np.frombuffer(raw, record[k].base, points, int(starts[k])) for k in (fields.index(c) for c in "xyz")]
        ).astype(np.float64)
    raise ScanFormatError(f"{path}: PCD DATA {' '.join(data)!r} is not ascii, binary or binary_compressed")


def _pcd_ascii(path: Path, body: bytes, points: int, values: int) -> np.ndarray:
    try:
        lines = body.decode("ascii").splitlines()
    except UnicodeDecodeError as error:
        raise ScanFormatError(f"{path}: ASCII PCD data has a non-ASCII byte at offset {error.start}") from None
    rows, rest = lines[:points], lines[points:]
    if len(rows) < points:
        raise ScanFormatError(f"{path}: truncated: POINTS is {points}, the file has {len(rows)} data lines")
    if any(line.strip() for line in rest):
        raise ScanFormatError(f"{path}: data after the {points} points that POINTS declares: {rest[0][:60]!r}")
    if not rows:
        return np.zeros((0, values))
    try:
        table = np.loadtxt(rows, comments=None, ndmin=2)
    except ValueError as error:
        raise ScanFormatError(f"{path}: ASCII PCD data: {error}") from None
    if table.shape != (points, values):
        raise ScanFormatError(
            f"{path}: ASCII PCD data: expected {points} lines of {values} values, found "
            f"{table.shape[0]} of {table.shape[1]}"
        )
    return table


def _pcd_decompress(path: Path, body: bytes, expected: int) -> bytes:
    """The LZF-decompressed data of a binary_compressed PCD, which starts with its compressed and uncompressed sizes
    (uint32 each); both are checked against the file and against POINTS x the record size."""
    if len(body) < 8:
        raise ScanFormatError(f"{path}: binary_compressed PCD data is {len(body)} bytes, shorter than its size prefix")
    compressed, uncompressed = struct.unpack_from("<II", body)
    if compressed != len(body) - 8 or uncompressed != expected:
        raise ScanFormatError(
            f"{path}: binary_compressed PCD says {compressed} compressed bytes holding "
            f"{uncompressed}; the file has {len(body) - 8} after the prefix, and POINTS x record "
            f"size is {expected}"
        )
    try:
        raw = _lzf_decompress(memoryview(body)[8:], expected)
    except ValueError as error:
        raise ScanFormatError(f"{path}: binary_compressed PCD data is not LZF: {error}") from None
    if len(raw) != expected:
        raise ScanFormatError(f"{path}: binary_compressed PCD data decompresses to {len(raw)} bytes, not {expected}")
    return bytes(raw)


def _lzf_decompress(data: memoryview, limit: int) -> bytearray:
    """liblzf's format: a control byte below 32 starts a literal run of control + 1 bytes; any other is a back
    reference of length (control >> 5) + 2 (plus an extra byte when the 3 bits are all set) and distance
    ((control & 31) << 8) + next byte + 1. Stops once the output passes `limit`; ValueError on data that is not LZF."""
    out, position = bytearray(), 0
    while position < len(data) and len(out) <= limit:
        control, position = data[position], position + 1
        if control < 32:
            if position + control + 1 > len(data):
                raise ValueError("the data ends inside a literal run")
            out += data[position : position + control + 1]
            position += control + 1
            continue
        length, extra = control >> 5, int(control >> 5 == 7)
        if position + extra >= len(data):
            raise ValueError("the data ends inside a back reference")
        length += 2 + (data[position] if extra else 0)
        distance = ((control & 31) << 8) + data[position + extra] + 1
        position += extra + 1
        if distance > len(out):
            raise ValueError("a back reference points before the start of the data")
        pattern = out[len(out) - distance :][:length]
        # An overlapping reference (distance < length) repeats the last `distance` bytes.
        out += (pattern * (length // len(pattern) + 1))[:length]
    return out


KITTI_RECORD = np.dtype("<f4")
"""A KITTI .bin is float32 (x, y, z, intensity) records, little-endian, as kiss-icp's KITTI dataloader reads it."""

PLAUSIBLE = 1e6
"""No scan coordinate or intensity reaches this magnitude (in metres, a thousand kilometres)."""


def _implausible(values: np.ndarray) -> str:
    """What makes `values` unlike measured coordinates and intensities, or '' when nothing does."""
    magnitude = np.abs(values)
    if not np.isfinite(values).all():
        return "NaN or infinite values"
    if (magnitude > PLAUSIBLE).any():
        return f"magnitudes up to {magnitude.max():.3g}"
    if ((magnitude > 0) & (magnitude < np.finfo(values.dtype).tiny)).any():
        return "subnormal values"
    return ""


def read_kitti_bin(path: Path) -> np.ndarray:
    """x, y, z (N, 3), float64, of a KITTI .bin of whole float32 (x, y, z, intensity) records. A float64 file read as
    float32 shows NaNs, subnormals or huge magnitudes (its low words are random mantissa bits), or, when its values are
    short binary fractions, zeros in every second word: both are refused, and said to look like float64 when the
    float64 reading is plausible. A genuine scan with x and z both 0 in every point would be refused too."""
    raw = path.read_bytes()
    if len(raw) == 0 or len(raw) % (4 * KITTI_RECORD.itemsize):
        raise ScanFormatError(
            f"{path}: {len(raw)} bytes is not a whole number of 16-byte KITTI records (float32 x, y, z, intensity)"
        )
    values = np.frombuffer(raw, KITTI_RECORD).reshape(-1, 4)
    words = np.frombuffer(raw, "<u4")
    problem = _implausible(values) or ("every second 32-bit word zero" if not words[::2].any() and words.any() else "")
    if problem:
        as_float64 = np.frombuffer(raw, "<f8")
        hint = (
            "; it looks like float64 data (read as float64 it is plausible): write it as float32, "
            "points.astype(np.float32).tofile(path)"
            if not _implausible(as_float64)
            else ""
        )
        raise ScanFormatError(f"{path}: read as float32 (x, y, z, intensity) it has {problem}{hint}")
    return values[:, :3].astype(np.float64)


def read_npy(path: Path) -> np.ndarray:
    """Points from a .npy array of real numbers (integer or float) of shape (N, 3), or (N, K > 3) whose columns 0-2
    are x, y, z and the rest (intensity, normals, ...) are ignored. Pickled (object) arrays are never loaded."""
    try:
        loaded = np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError, zipfile.BadZipFile) as error:
        raise ScanFormatError(f"{path}: not a readable .npy array of numbers: {error}") from None
    if not isinstance(loaded, np.ndarray):
        names = ", ".join(loaded.files)
        loaded.close()
        raise ScanFormatError(f"{path}: an .npz archive (arrays: {names}), not a .npy array; save points with np.save")
    if loaded.dtype.kind not in "iuf":
        raise ScanFormatError(f"{path}: holds {loaded.dtype} values; a scan needs real numbers (integer or float)")
    if loaded.ndim != 2 or loaded.shape[1] < 3:
        raise ScanFormatError(
            f"{path}: expected an (N, 3) array, or (N, K > 3) with x, y, z first; got shape {loaded.shape}"
        )
    return np.asarray(loaded[:, :3], dtype=np.float64)


_READERS = {".ply": read_ply, ".pcd": read_pcd, ".npy": read_npy, ".bin": read_kitti_bin}


def read_scan(path: Path | str) -> np.ndarray:
    """Points (N, 3) float64 from .ply, .pcd, .npy or .bin (KITTI). FileNotFoundError when there is no such file;
    ScanFormatError, naming the file and what it found, for anything else it cannot read exactly."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no scan at {path}")
    if not path.is_file():
        raise ScanFormatError(f"{path} is {'a directory' if path.is_dir() else 'not a regular file'}, not a scan file")
    reader = _READERS.get(path.suffix.lower())
    if reader is None:
        raise ScanFormatError(f"{path}: unknown scan format {path.suffix!r} (use {', '.join(_READERS)})")
    return reader(path)
