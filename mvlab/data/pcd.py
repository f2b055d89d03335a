"""PCD point-cloud files (PCL format v0.7), read with pypcd4, and labelled PCD datasets.

pypcd4 parses the header and ``DATA ascii``, ``binary`` and ``binary_compressed`` with any
FIELDS (Washington's ``x y z rgb imX imY`` included). This wrapper checks the data against the
header (POINTS = WIDTH x HEIGHT, as many points as POINTS), names the file and, where one exists,
the line (1-based) in every error, and unpacks colour from an ``rgb`` or ``rgba`` field packed
as 0x00RRGGBB: the bits of a float32 (TYPE F) or a uint32 (TYPE U/I). In ASCII files an integer
token in a float ``rgb`` column is the packed uint32 (how current PCL writes it); it is read
back exactly (pypcd4 alone would round it to float32).
"""

from __future__ import annotations

import io
import re
import struct
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path

import numpy as np
import pydantic
from numpy.typing import ArrayLike
from pypcd4 import MetaData, PointCloud

_PADDING = "#$%&~~"  # prefix pypcd4 gives the padding fields named "_"
_ROW = re.compile(r"at row (\d+)")


class PcdError(ValueError):
    """A PCD file that breaks the format; the message names the file and the line."""

    def __init__(self, path: Path, message: str, line: int | None = None) -> None:
        where = f"{path}" if line is None else f"{path}, line {line}"
        super().__init__(f"{where}: {message}")
        self.path = path
        self.message = message
        self.line = line


class DatasetError(ValueError):
    """A dataset root that is missing, does not follow its layout, or holds no usable view."""


@dataclass(frozen=True)
class PcdFile:
    """A parsed PCD file; ``columns`` maps field name -> (N,) or (N, COUNT) array (padding
    fields ``_`` are dropped); ``lines`` maps each header keyword to its line number."""

    path: Path
    fields: tuple[str, ...]
    width: int
    height: int
    viewpoint: tuple[float, ...]
    data: str
    lines: dict[str, int] = field(repr=False)
    columns: dict[str, np.ndarray] = field(repr=False)

    @property
    def num_points(self) -> int:
        return self.width * self.height

    def points(self) -> np.ndarray:
        """x y z as float32 (N, 3), in the file's units (metres for Washington and Restaurant)."""
        missing = [name for name in "xyz" if name not in self.columns]
        if missing:
            raise PcdError(self.path, f"no {'/'.join(missing)} field (FIELDS "
                           f"{' '.join(self.fields)})", self.lines.get("FIELDS"))
        return np.stack([self.columns[n] for n in "xyz"], axis=1).astype(np.float32)

    def colors(self) -> np.ndarray:
        """RGB as uint8 (N, 3), unpacked from the ``rgb`` or ``rgba`` field."""
        name = "rgb" if "rgb" in self.columns else "rgba" if "rgba" in self.columns else None
        if name is None:
            raise PcdError(self.path, f"no rgb field (FIELDS {' '.join(self.fields)})",
                           self.lines.get("FIELDS"))
        return unpack_rgb(self.columns[name])


def unpack_rgb(packed: ArrayLike) -> np.ndarray:
    """float32 bits or uint32 values 0x00RRGGBB (N,) -> uint8 (N, 3) RGB."""
    p = np.asarray(packed)
    bits = p.astype(np.float32).view(np.uint32) if p.dtype.kind == "f" else p.astype(np.uint32)
    shifts = np.array([16, 8, 0], dtype=np.uint32)
    return ((bits[:, None] >> shifts) & 0xFF).astype(np.uint8)


def read_pcd(path: str | PathLike[str]) -> PcdFile:
    """Parse a PCD file with pypcd4 and check its data against its header."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise PcdError(path, f"cannot read ({e.strerror})") from e
    header, lines, body = _split_header(path, raw)
    try:
        meta = MetaData.parse_header(header)
    except pydantic.ValidationError as e:
        problems = "; ".join(f"{'.'.join(map(str, err['loc'])).upper() or 'header'}: "
                             f"{err['msg']}" for err in e.errors())
        raise PcdError(path, f"bad header: {problems}") from e
    if meta.points != meta.width * meta.height:
        raise PcdError(path, f"bad header: POINTS {meta.points} != WIDTH {meta.width} x HEIGHT "
                       f"{meta.height}", lines.get("POINTS"))
    data = meta.data.value
    if data == "binary" and len(body) != meta.points * meta.build_dtype().itemsize:
        expected = meta.points * meta.build_dtype().itemsize
        what = "truncated data" if len(body) < expected else "data past the last point"
        raise PcdError(path, f"{what}: POINTS {meta.points} needs {expected} bytes after line "
                       f"{lines['DATA']}, found {len(body)}")
    try:
        cloud = PointCloud.from_fileobj(io.BytesIO(raw))
    except (ValueError, RuntimeError, struct.error, UnicodeDecodeError) as e:
        row = _ROW.search(str(e))  # numpy counts rows from 0 in conversion errors, else from 1
        line = None if row is None or data != "ascii" else (
            lines["DATA"] + int(row.group(1)) + ("could not convert" in str(e)))
        raise PcdError(path, f"cannot parse {data} data: {e}", line) from e
    table = np.atleast_1d(cloud.pc_data)
    if len(table) != meta.points:
        raise PcdError(path, f"truncated data: POINTS {meta.points} but {len(table)} points "
                       f"after line {lines['DATA']}")
    columns = {}
    for name, count in zip(meta.fields, meta.count, strict=True):
        if name.startswith(_PADDING):
            continue
        names = [name] if count == 1 else [f"{name}__{i:04d}" for i in range(count)]
        column = np.stack([table[n] for n in names], axis=1) if count > 1 else table[name]
        columns[name] = np.ascontiguousarray(column)
    if data == "ascii":
        _exact_ascii_colours(meta, body, columns)
    fields = tuple("_" if f.startswith(_PADDING) else f for f in meta.fields)
    return PcdFile(path=path, fields=fields, width=meta.width, height=meta.height,
                   viewpoint=tuple(meta.viewpoint), data=data, lines=lines, columns=columns)


def _split_header(path: Path, raw: bytes) -> tuple[list[str], dict[str, int], bytes]:
    """Header lines (without comments), keyword -> line number, and the bytes after DATA."""
    header: list[str] = []
    lines: dict[str, int] = {}
    offset = 0
    number = 0
    while offset < len(raw):
        end = raw.find(b"\n", offset)
        end = len(raw) if end < 0 else end
        number += 1
        try:
            text = raw[offset:end].decode("ascii").strip()
        except UnicodeDecodeError as e:
            raise PcdError(path, "bad header: non-ASCII bytes", number) from e
        offset = end + 1
        if not text or text.startswith("#"):
            continue
        key = text.split()[0].upper()
        header.append(text)
        lines[key] = number
        if key == "DATA":
            return header, lines, raw[offset:]
    raise PcdError(path, "bad header: no DATA line", number or None)


def _exact_ascii_colours(meta: MetaData, body: bytes, columns: dict[str, np.ndarray]) -> None:
    """Re-read integer tokens of a float32 ``rgb``/``rgba`` ASCII column exactly as uint32 bits."""
    offsets = np.cumsum((0, *meta.count))
    for name in ("rgb", "rgba"):
        column = columns.get(name)
        if column is None or column.dtype != np.float32 or not np.any(column >= 1.0):
            continue
        index = int(offsets[meta.fields.index(name)])
        wide = np.loadtxt(io.BytesIO(body), usecols=index, dtype=np.float64, ndmin=1)
        packed = (wide >= 1.0) & (wide == np.floor(wide)) & (wide < 2.0**32)
        bits = np.where(packed, wide, 0).astype(np.uint32).view(np.float32)
        columns[name] = np.where(packed, bits, column)


def load_cloud(path: str | PathLike[str]) -> tuple[np.ndarray, np.ndarray]:
    """(points float32 (N, 3), colors uint8 (N, 3)) of a PCD file; points with a non-finite
    coordinate (PCL's invalid pixels) are dropped."""
    pcd = read_pcd(path)
    points, colors = pcd.points(), pcd.colors()
    keep = np.all(np.isfinite(points), axis=1)
    return points[keep], colors[keep]


def unusable_view(path: str | PathLike[str], min_points: int) -> tuple[str, PcdError] | None:
    """Why a PCD view cannot be used, as (reason, error naming file and line), else None.

    Reasons: ``empty`` (POINTS 0), ``all_nan`` (no point with finite x y z), ``too_small``
    (fewer than ``min_points`` finite points).
    """
    pcd = read_pcd(path)
    line = pcd.lines.get("POINTS")
    if pcd.num_points == 0:
        return "empty", PcdError(pcd.path, "empty view: POINTS 0", line)
    finite = int(np.count_nonzero(np.all(np.isfinite(pcd.points()), axis=1)))
    if finite == 0:
        return "all_nan", PcdError(pcd.path, f"all {pcd.num_points} points are NaN", line)
    if finite < min_points:
        return "too_small", PcdError(pcd.path, f"{finite} finite points, fewer than "
                                     f"dataset.min_points={min_points}", line)
    return None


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
