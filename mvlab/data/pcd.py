"""PCD point-cloud files (PCL format v0.7): a strict reader, a writer, and labelled PCD datasets.

Supported: ``DATA ascii`` and ``DATA binary`` (little-endian), any FIELDS with TYPE F/I/U, SIZE
1/2/4/8 and COUNT >= 1. ``binary_compressed`` is rejected. Colour comes from an ``rgb`` or
``rgba`` field packed as 0x00RRGGBB, stored either as the bits of a float32 (TYPE F) or as a
uint32 (TYPE U/I). In ASCII files an integer token in a float ``rgb`` column is read as the
packed uint32 (how current PCL writes it) and any other token as the float whose bits hold the
colour. Every error names the file and, where one exists, the offending line (1-based).
"""

from __future__ import annotations

import re
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from functools import reduce
from os import PathLike
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

HEADER_KEYS = (
    "VERSION", "FIELDS", "SIZE", "TYPE", "COUNT", "WIDTH", "HEIGHT", "VIEWPOINT", "POINTS", "DATA"
)
OPTIONAL_KEYS = frozenset({"COUNT", "VIEWPOINT"})
DEFAULT_VIEWPOINT = (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
_KINDS = {"F": "f", "I": "i", "U": "u"}
_SIZES = {"F": (4, 8), "I": (1, 2, 4, 8), "U": (1, 2, 4, 8)}
_ASCII_FORMATS = {"f4": "%.9g", "f8": "%.17g"}


class PcdError(ValueError):
    """A PCD file that breaks the format; the message names the file and the line."""

    def __init__(self, path: Path, message: str, line: int | None = None) -> None:
        where = f"{path}" if line is None else f"{path}, line {line}"
        super().__init__(f"{where}: {message}")
        self.path = path
        self.line = line


class DatasetError(ValueError):
    """A dataset root that is missing or does not follow its layout."""


@dataclass(frozen=True)
class PcdField:
    """One FIELDS entry: name, SIZE in bytes, TYPE (F, I or U) and COUNT."""

    name: str
    size: int
    type: str
    count: int = 1

    @property
    def dtype(self) -> np.dtype:
        return np.dtype(f"<{_KINDS[self.type]}{self.size}")


@dataclass(frozen=True)
class PcdFile:
    """A parsed PCD file; ``columns`` maps field name -> (N,) or (N, COUNT) array (padding
    fields ``_`` are dropped)."""

    path: Path
    fields: tuple[PcdField, ...]
    width: int
    height: int
    viewpoint: tuple[float, ...]
    data: str
    columns: dict[str, np.ndarray] = field(repr=False)

    @property
    def num_points(self) -> int:
        return self.width * self.height

    def points(self) -> np.ndarray:
        """x y z as float32 (N, 3), in the file's units (metres for Washington and Restaurant)."""
        missing = [name for name in "xyz" if name not in self.columns]
        if missing:
            raise PcdError(self.path, f"no {'/'.join(missing)} field (FIELDS "
                           f"{' '.join(f.name for f in self.fields)})")
        return np.stack([self.columns[n] for n in "xyz"], axis=1).astype(np.float32)

    def colors(self) -> np.ndarray:
        """RGB as uint8 (N, 3), unpacked from the ``rgb`` or ``rgba`` field."""
        name = "rgb" if "rgb" in self.columns else "rgba" if "rgba" in self.columns else None
        if name is None:
            raise PcdError(self.path, f"no rgb field (FIELDS "
                           f"{' '.join(f.name for f in self.fields)})")
        return unpack_rgb(self.columns[name])


def pack_rgb(colors: ArrayLike) -> np.ndarray:
    """uint8 (N, 3) RGB -> float32 (N,) whose bits are 0x00RRGGBB (PCL's ``rgb`` field)."""
    c = np.asarray(colors)
    if c.ndim != 2 or c.shape[1] != 3:
        raise ValueError(f"pack_rgb: colors must be (N, 3), got {c.shape}")
    c = c.astype(np.uint32)
    return ((c[:, 0] << 16) | (c[:, 1] << 8) | c[:, 2]).view(np.float32)


def unpack_rgb(packed: ArrayLike) -> np.ndarray:
    """float32 bits or uint32 values 0x00RRGGBB (N,) -> uint8 (N, 3) RGB."""
    p = np.asarray(packed)
    bits = p.astype(np.float32).view(np.uint32) if p.dtype.kind == "f" else p.astype(np.uint32)
    shifts = np.array([16, 8, 0], dtype=np.uint32)
    return ((bits[:, None] >> shifts) & 0xFF).astype(np.uint8)


def read_pcd(path: str | PathLike[str]) -> PcdFile:
    """Parse a PCD file strictly (header order, field counts, data size)."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise PcdError(path, f"cannot read ({e.strerror})") from e
    header, body, data_line = _parse_header(path, raw)
    fields = header["fields"]
    n = header["width"] * header["height"]
    if header["data"] == "ascii":
        table = _read_ascii(path, body, fields, n, data_line)
    else:
        table = _read_binary(path, body, fields, n, data_line)
    return PcdFile(
        path=path,
        fields=fields,
        width=header["width"],
        height=header["height"],
        viewpoint=header["viewpoint"],
        data=header["data"],
        columns=table,
    )


def load_cloud(path: str | PathLike[str]) -> tuple[np.ndarray, np.ndarray]:
    """(points float32 (N, 3), colors uint8 (N, 3)) of a PCD file; points with a non-finite
    coordinate (PCL's invalid pixels) are dropped."""
    pcd = read_pcd(path)
    points, colors = pcd.points(), pcd.colors()
    keep = np.all(np.isfinite(points), axis=1)
    return points[keep], colors[keep]


def write_pcd(
    path: str | PathLike[str],
    columns: Mapping[str, ArrayLike],
    data: str = "ascii",
    height: int = 1,
    viewpoint: Sequence[float] = DEFAULT_VIEWPOINT,
) -> None:
    """Write ``columns`` (name -> (N,) or (N, COUNT) array; dtype gives TYPE and SIZE) as PCD.

    Use ``pack_rgb`` for a float ``rgb`` field. ``data`` is ``ascii`` or ``binary``.
    """
    path = Path(path)
    if data not in ("ascii", "binary"):
        raise ValueError(f"write_pcd {path}: data must be 'ascii' or 'binary', got {data!r}")
    arrays = {name: np.asarray(col) for name, col in columns.items()}
    if not arrays:
        raise ValueError(f"write_pcd {path}: no columns")
    n = {a.shape[0] if a.ndim else -1 for a in arrays.values()}
    if len(n) != 1 or -1 in n:
        raise ValueError(f"write_pcd {path}: columns must share their first dimension")
    num = n.pop()
    if height < 1 or num % height:
        raise ValueError(f"write_pcd {path}: {num} points do not fill height {height}")
    fields = []
    for name, a in arrays.items():
        kind = {"f": "F", "i": "I", "u": "U"}.get(a.dtype.kind)
        if kind is None or a.ndim > 2 or a.dtype.itemsize not in _SIZES[kind]:
            raise ValueError(f"write_pcd {path}: column {name!r} has unsupported dtype "
                             f"{a.dtype} or shape {a.shape}")
        fields.append(PcdField(name, a.dtype.itemsize, kind, a.shape[1] if a.ndim == 2 else 1))
    lines = [
        "# .PCD v0.7 - Point Cloud Data file format",
        "VERSION 0.7",
        "FIELDS " + " ".join(f.name for f in fields),
        "SIZE " + " ".join(str(f.size) for f in fields),
        "TYPE " + " ".join(f.type for f in fields),
        "COUNT " + " ".join(str(f.count) for f in fields),
        f"WIDTH {num // height}",
        f"HEIGHT {height}",
        "VIEWPOINT " + " ".join(f"{v:g}" for v in viewpoint),
        f"POINTS {num}",
        f"DATA {data}",
    ]
    head = ("\n".join(lines) + "\n").encode("ascii")
    if data == "binary":
        record = np.empty(num, dtype=_record_dtype(fields))
        for i, a in enumerate(arrays.values()):
            record[f"f{i}"] = a
        path.write_bytes(head + record.tobytes())
        return
    parts = []
    for f, a in zip(fields, arrays.values(), strict=True):
        fmt = _ASCII_FORMATS.get(f.dtype.str[1:], "%d")
        flat = a.astype(f.dtype).reshape(num, f.count)
        parts.extend(np.char.mod(fmt, flat[:, j]) for j in range(f.count))
    rows = reduce(lambda left, right: np.char.add(np.char.add(left, " "), right), parts)
    path.write_bytes(head + ("\n".join(rows.tolist()) + "\n").encode("ascii"))


def _record_dtype(fields: Sequence[PcdField]) -> np.dtype:
    """Packed little-endian record of one point; field i is named ``f{i}``."""
    return np.dtype([
        (f"f{i}", f.dtype, (f.count,)) if f.count > 1 else (f"f{i}", f.dtype)
        for i, f in enumerate(fields)
    ])


def _parse_header(path: Path, raw: bytes) -> tuple[dict, bytes, int]:
    """Header values, the data bytes after the DATA line, and the DATA line's number."""
    header: dict = {"viewpoint": DEFAULT_VIEWPOINT}
    expected = 0
    offset = 0
    line_no = 0
    while True:
        if offset >= len(raw):
            raise PcdError(path, f"bad header: ends before {HEADER_KEYS[expected]}", line_no)
        end = raw.find(b"\n", offset)
        if end < 0:
            end = len(raw)
        line_no += 1
        try:
            text = raw[offset:end].decode("ascii").strip()
        except UnicodeDecodeError as e:
            raise PcdError(path, "bad header: non-ASCII bytes", line_no) from e
        offset = end + 1
        if not text or text.startswith("#"):
            continue
        key, *values = text.split()
        position = expected
        while position < len(HEADER_KEYS) and HEADER_KEYS[position] != key and (
            HEADER_KEYS[position] in OPTIONAL_KEYS
        ):
            position += 1
        if position == len(HEADER_KEYS) or HEADER_KEYS[position] != key:
            raise PcdError(path, f"bad header: expected {HEADER_KEYS[expected]}, found {key!r}",
                           line_no)
        expected = position + 1
        _header_entry(path, line_no, key, values, header)
        if key == "DATA":
            return header, raw[offset:], line_no


def _header_entry(path: Path, line: int, key: str, values: list[str], header: dict) -> None:
    """Validate one header line and store its value in ``header``."""

    def ints(minimum: int) -> list[int]:
        try:
            out = [int(v) for v in values]
        except ValueError as e:
            raise PcdError(path, f"bad header: {key} must be integers, got {values}", line) from e
        if any(v < minimum for v in out):
            raise PcdError(path, f"bad header: {key} values must be >= {minimum}", line)
        return out

    def one_int() -> int:
        if len(values) != 1:
            raise PcdError(path, f"bad header: {key} takes one value, got {len(values)}", line)
        return ints(0)[0]

    def per_field() -> None:
        if len(values) != len(header["names"]):
            raise PcdError(path, f"wrong field count: {key} lists {len(values)} entries for "
                           f"{len(header['names'])} FIELDS", line)

    if key == "VERSION":
        if values not in (["0.7"], [".7"]):
            raise PcdError(path, f"bad header: unsupported VERSION {' '.join(values)}", line)
    elif key == "FIELDS":
        named = [v for v in values if v != "_"]
        if not values or len(set(named)) != len(named):
            raise PcdError(path, f"bad header: FIELDS must be distinct names, got {values}", line)
        header["names"] = values
        header["counts"] = [1] * len(values)
    elif key == "SIZE":
        per_field()
        header["sizes"] = ints(1)
    elif key == "TYPE":
        per_field()
        for name, size, kind in zip(header["names"], header["sizes"], values, strict=True):
            if kind not in _SIZES or size not in _SIZES[kind]:
                raise PcdError(path, f"bad header: field {name!r} has TYPE {kind} with SIZE "
                               f"{size}", line)
        header["types"] = values
    elif key == "COUNT":
        per_field()
        header["counts"] = ints(1)
    elif key == "WIDTH":
        header["width"] = one_int()
    elif key == "HEIGHT":
        header["height"] = one_int()
    elif key == "VIEWPOINT":
        try:
            viewpoint = tuple(float(v) for v in values)
        except ValueError as e:
            raise PcdError(path, f"bad header: VIEWPOINT must be numbers, got {values}",
                           line) from e
        if len(viewpoint) != 7:
            raise PcdError(path, f"bad header: VIEWPOINT takes 7 values, got {len(values)}",
                           line)
        header["viewpoint"] = viewpoint
    elif key == "POINTS":
        points = one_int()
        if points != header["width"] * header["height"]:
            raise PcdError(path, f"bad header: POINTS {points} != WIDTH {header['width']} x "
                           f"HEIGHT {header['height']}", line)
    elif key == "DATA":
        if values not in (["ascii"], ["binary"]):
            raise PcdError(path, f"unsupported DATA {' '.join(values)} (ascii or binary)", line)
        header["data"] = values[0]
        header["fields"] = tuple(
            PcdField(*spec)
            for spec in zip(header["names"], header["sizes"], header["types"], header["counts"],
                            strict=True)
        )


def _read_binary(
    path: Path, body: bytes, fields: tuple[PcdField, ...], n: int, data_line: int
) -> dict[str, np.ndarray]:
    dtype = _record_dtype(fields)
    expected = n * dtype.itemsize
    if len(body) < expected:
        raise PcdError(path, f"truncated data: POINTS {n} needs {expected} bytes after line "
                       f"{data_line}, found {len(body)}")
    if len(body) > expected:
        raise PcdError(path, f"{len(body) - expected} bytes after the last of {n} points")
    record = np.frombuffer(body, dtype=dtype, count=n)
    return {f.name: record[f"f{i}"].copy() for i, f in enumerate(fields) if f.name != "_"}


def _read_ascii(
    path: Path, body: bytes, fields: tuple[PcdField, ...], n: int, data_line: int
) -> dict[str, np.ndarray]:
    try:
        lines = body.decode("ascii").splitlines()
    except UnicodeDecodeError as e:
        raise PcdError(path, "ASCII data holds non-ASCII bytes") from e
    while lines and not lines[-1].strip():
        lines.pop()
    width = sum(f.count for f in fields)
    tokens = np.fromiter(map(len, map(str.split, lines)), dtype=np.int64, count=len(lines))
    bad = np.flatnonzero(tokens != width)
    if bad.size:
        line = data_line + 1 + int(bad[0])
        raise PcdError(path, f"wrong field count: expected {width} values (FIELDS "
                       f"{' '.join(f.name for f in fields)}), found {tokens[bad[0]]}", line)
    if len(lines) < n:
        raise PcdError(path, f"truncated data: POINTS {n} but only {len(lines)} data lines "
                       f"(file ends at line {data_line + len(lines)})")
    if len(lines) > n:
        raise PcdError(path, f"more data lines than POINTS {n}", data_line + 1 + n)
    table = np.array(" ".join(lines).split()).reshape(n, width)
    columns: dict[str, np.ndarray] = {}
    start = 0
    for f in fields:
        text = table[:, start : start + f.count]
        start += f.count
        if f.name == "_":
            continue
        values = _parse_column(path, text, f, data_line)
        columns[f.name] = values[:, 0] if f.count == 1 else values
    return columns


def _parse_column(path: Path, text: np.ndarray, f: PcdField, data_line: int) -> np.ndarray:
    """Convert an (N, COUNT) array of tokens to the field's dtype."""
    try:
        if f.type == "F" and f.name in ("rgb", "rgba") and f.size == 4:
            packed = np.char.isdigit(text)
            out = np.where(packed, "0", text).astype(np.float32)
            bits = np.where(packed, text, "0").astype(np.uint64).astype(np.uint32)
            return np.where(packed, bits.view(np.float32), out)
        if f.type == "F":
            return text.astype(f.dtype)
        wide = text.astype(np.uint64 if f.dtype == np.uint64 else np.int64)
        info = np.iinfo(f.dtype)
        if np.any(wide < info.min) or np.any(wide > info.max):
            row = int(np.argmax(np.any((wide < info.min) | (wide > info.max), axis=1)))
            raise PcdError(path, f"value out of range for field {f.name!r} ({f.dtype})",
                           data_line + 1 + row)
        return wide.astype(f.dtype)
    except (ValueError, OverflowError) as e:
        if isinstance(e, PcdError):
            raise
        row = _first_bad_row(text, f)
        raise PcdError(path, f"cannot parse field {f.name!r} as {f.dtype}: "
                       f"{' '.join(text[row])!r}", data_line + 1 + row) from e


def _first_bad_row(text: np.ndarray, f: PcdField) -> int:
    """Row of the first token that does not parse (error path only)."""
    convert = float if f.type == "F" else int
    for row, tokens in enumerate(text):
        try:
            [convert(t) for t in tokens]
        except ValueError:
            return row
    return 0


_NATURAL = re.compile(r"(\d+)")


def natural_key(name: str) -> tuple:
    """Sort key that orders embedded numbers numerically ("view2" before "view10")."""
    return tuple(int(p) if p.isdigit() else p for p in _NATURAL.split(name))


@dataclass(frozen=True)
class PcdSample:
    """One view of a labelled PCD dataset; ``load()`` reads it only when asked."""

    category: str
    instance_id: str
    view_id: str
    path: Path

    def load(self) -> tuple[np.ndarray, np.ndarray]:
        """(points float32 (N, 3) in metres, colors uint8 (N, 3))."""
        return load_cloud(self.path)


class PcdDataset(Sequence[PcdSample]):
    """A deterministic, sorted list of PCD samples under ``root``."""

    layout = ""

    def __init__(self, root: str | PathLike[str], samples: Sequence[PcdSample]) -> None:
        self.root = Path(root)
        self._samples = tuple(samples)

    @classmethod
    def pcd_files(cls, root: str | PathLike[str]) -> list[Path]:
        """Every ``.pcd`` file under ``root``; DatasetError if root is missing or has none."""
        root = Path(root)
        if not root.is_dir():
            raise DatasetError(f"{cls.__name__}: dataset root {root} does not exist or is not "
                               f"a directory (expected layout {cls.layout})")
        files = sorted(root.rglob("*.pcd"))
        if not files:
            raise DatasetError(f"{cls.__name__}: no PCD files under {root} (expected layout "
                               f"{cls.layout})")
        return files

    @property
    def samples(self) -> tuple[PcdSample, ...]:
        return self._samples

    @property
    def categories(self) -> tuple[str, ...]:
        """Sorted category names."""
        return tuple(sorted({s.category for s in self._samples}))

    def __len__(self) -> int:
        return len(self._samples)

    def __getitem__(self, index):  # type: ignore[override]
        return self._samples[index]

    def __iter__(self) -> Iterator[PcdSample]:
        return iter(self._samples)

    def load(self, index: int) -> tuple[np.ndarray, np.ndarray]:
        """Points and colours of sample ``index``."""
        return self._samples[index].load()
