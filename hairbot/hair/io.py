"""Hair files: USC-HairSalon `.data`, Cem Yuksel's `.hair`, and hairbot's own `.npz`.

`load_hair(path)` and `save_hair(strands, path)` dispatch on the suffix. Every reader checks the whole file
before returning (size against the counts it declares, magic, finite coordinates, consistent counts) and
raises a one-line `HairFileError(path, problem)` otherwise; nothing half-read is returned. Writers go through
a temporary file in the same folder and `os.replace`, so a crash never leaves a half-written file behind.

Formats (all little-endian):

- `.data` (USC-HairSalon, Hu et al. 2015): int32 strand count, then per strand an int32 vertex count and that
  many float32 xyz. One-vertex strands mark bare scalp points; they are dropped on reading. The dataset's frame
  is about 1 unit = 1 m with y up and the face toward +z, and its head is not at the origin; it is not the
  head frame, and nothing here guesses the offset: pass `transform` (see `similarity_transform` and
  `Y_UP_TO_HEAD_AXES`) with the head centre measured on the dataset's own head mesh.
- `.hair` (Cem Yuksel, www.cemyuksel.com/research/hairmodels): a 128-byte header ("HAIR", uint32 hair count,
  uint32 point count, uint32 flags, uint32 default segments, float32 default thickness, float32 default
  transparency, float32[3] default colour, char[88] info), then the arrays the flags announce, in this order:
  segments (bit 0, uint16 per hair, points - 1), points (bit 1, float32 xyz), thickness (bit 2, float32 per
  point), transparency (bit 3, float32 per point), colour (bit 4, float32 rgb per point). Hairs of zero
  segments are dropped like USC's bare points. Written with segments and points only.
- `.npz` (hairbot): `format_version` (int, `FORMAT_VERSION`), `positions` float32 [S, N, 3] m in the head
  frame, `style` (str), and `twist_gap` (int) when the strands carry one. The only format that keeps metadata.
"""

from __future__ import annotations

import io
import zipfile
from collections.abc import Sequence
from pathlib import Path
from typing import BinaryIO

import numpy as np

from hairbot.errors import ConfigError, HairFileError
from hairbot.files import atomic_write
from hairbot.hair.strands import InvalidStrands, Strands

FORMAT_VERSION = 1
"""Version of hairbot's `.npz` hair format that `save_hair` writes and `load_hair` reads."""

SUFFIXES = (".data", ".hair", ".npz")
"""File suffixes `load_hair` and `save_hair` understand."""

Y_UP_TO_HEAD_AXES = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])
"""Rotation from y-up, face-toward-+z axes (USC-HairSalon, most graphics tools) to the head frame's z-up,
face-toward-+y axes: (x, y, z) -> (-x, z, y). A proper rotation (det +1), so curls keep their handedness."""

_HAIR_HEADER = np.dtype(
    [
        ("magic", "S4"),
        ("hairs", "<u4"),
        ("points", "<u4"),
        ("flags", "<u4"),
        ("segments", "<u4"),
        ("thickness", "<f4"),
        ("transparency", "<f4"),
        ("color", "<f4", 3),
        ("info", "S88"),
    ]
)
_HAIR_MAGIC = b"HAIR"
_HAIR_SEGMENTS, _HAIR_POINTS, _HAIR_THICKNESS, _HAIR_TRANSPARENCY, _HAIR_COLOR = 1, 2, 4, 8, 16
_NPZ_MAGIC = b"PK\x03\x04"


# ---------------------------------------------------------------------------------------------------------
def load_hair(path: str | Path, *, num_vertices: int | None = None, transform: np.ndarray | None = None) -> Strands:
    """Read a hair file (format from the suffix) into `Strands`.

    num_vertices: resample every strand by arc length to this many vertices. When None, `.npz` files and
    files whose strands all have the same vertex count come back exactly as stored; a `.data`/`.hair` file
    with varying counts is resampled to its largest count.
    transform: optional 4x4 homogeneous matrix applied to every point (p' = R p + t) before anything else,
    e.g. `similarity_transform(rotation=Y_UP_TO_HEAD_AXES, translation=...)` for USC-HairSalon files.
    `.data`/`.hair` strands get the file's stem as `style` and no `twist_gap`.
    """
    path = Path(path)
    matrix = None if transform is None else _checked_transform(transform)
    suffix = _suffix(path)
    data = _read_bytes(path)
    if suffix == ".npz":
        strands = _parse_npz(path, data)
        polylines = list(strands.positions) if (matrix is not None or num_vertices is not None) else None
        style, twist_gap = strands.style, strands.twist_gap
    else:
        polylines = _parse_usc_data(path, data) if suffix == ".data" else _parse_cy_hair(path, data)
        if not polylines:
            raise HairFileError(path, "holds no strand with 2 or more vertices")
        strands, style, twist_gap = None, path.stem, None
    if polylines is None:
        return strands
    if matrix is not None:
        polylines = [p.astype(np.float64) @ matrix[:3, :3].T + matrix[:3, 3] for p in polylines]
    counts = {len(p) for p in polylines}
    try:
        if num_vertices is None and len(counts) == 1:
            return Strands(np.stack(polylines), style=style, twist_gap=twist_gap)
        n = max(counts) if num_vertices is None else num_vertices
        return Strands.from_polylines(polylines, n, style=style, twist_gap=twist_gap)
    except InvalidStrands as exc:
        raise HairFileError(path, _one_line(exc)) from None


def save_hair(strands: Strands, path: str | Path) -> None:
    """Write strands to a hair file, format from the suffix (only `.npz` keeps `style` and `twist_gap`).
    Creates the parent folder; replaces an existing file atomically."""
    path = Path(path)
    if not isinstance(strands, Strands):
        raise HairFileError(path, f"expected Strands to write, received {type(strands).__name__}")
    suffix = _suffix(path)
    if suffix == ".hair" and strands.num_vertices - 1 > np.iinfo(np.uint16).max:
        raise HairFileError(
            path, f".hair holds at most 65535 segments per hair, strands have {strands.num_vertices - 1}"
        )
    writer = {".data": _write_usc_data, ".hair": _write_cy_hair, ".npz": _write_npz}[suffix]
    atomic_write(path, lambda f: writer(f, strands))


def similarity_transform(
    *, scale: float = 1.0, rotation: np.ndarray | None = None, translation: Sequence[float] | None = None
) -> np.ndarray:
    """4x4 homogeneous matrix p -> rotation @ (scale * p) + translation (rotation default identity, m)."""
    r = np.eye(3) if rotation is None else np.asarray(rotation, dtype=np.float64)
    t = np.zeros(3) if translation is None else np.asarray(translation, dtype=np.float64)
    if r.shape != (3, 3) or not np.allclose(r @ r.T, np.eye(3), atol=1e-6) or np.linalg.det(r) <= 0:
        raise ConfigError(f"rotation must be a 3x3 proper rotation matrix, received {r.tolist()}")
    if t.shape != (3,) or not np.isfinite(t).all():
        raise ConfigError(f"translation must be 3 finite numbers, received {t.tolist()}")
    if not (np.isfinite(scale) and scale > 0):
        raise ConfigError(f"scale must be a finite number > 0, received {scale!r}")
    m = np.eye(4)
    m[:3, :3] = r * float(scale)
    m[:3, 3] = t
    return m


# ---------------------------------------------------------------------------------------------------------
# Readers: bytes -> polylines (or Strands for .npz). Each raises HairFileError(path, one line).
def _parse_usc_data(path: Path, data: bytes) -> list[np.ndarray]:
    size = len(data)
    if size < 4:
        raise HairFileError(path, f"truncated: {size} bytes, expected at least 4 (int32 strand count)")
    count = int(np.frombuffer(data, "<i4", 1)[0])
    if count < 0:
        raise HairFileError(path, f"strand count is negative ({count})")
    if 4 + 4 * count > size:
        raise HairFileError(path, f"truncated: {count} strands need at least {4 + 4 * count} bytes, file has {size}")
    polylines = []
    offset = 4
    for i in range(count):
        if offset + 4 > size:
            raise HairFileError(path, f"truncated at strand {i} of {count}: no vertex count (file has {size} bytes)")
        n = int(np.frombuffer(data, "<i4", 1, offset)[0])
        offset += 4
        if n < 0:
            raise HairFileError(path, f"strand {i} has a negative vertex count ({n})")
        if offset + 12 * n > size:
            raise HairFileError(
                path, f"truncated in strand {i} of {count}: {n} vertices need {12 * n} bytes, {size - offset} left"
            )
        if n >= 2:
            p = np.frombuffer(data, "<f4", 3 * n, offset).reshape(n, 3)
            if not np.isfinite(p).all():
                raise HairFileError(path, f"strand {i} has non-finite coordinates")
            polylines.append(p.astype(np.float32))
        offset += 12 * n
    if offset != size:
        raise HairFileError(path, f"inconsistent counts: {size - offset} bytes left after the {count} strands declared")
    return polylines


def _parse_cy_hair(path: Path, data: bytes) -> list[np.ndarray]:
    size = len(data)
    if size < 4 or data[:4] != _HAIR_MAGIC:
        raise HairFileError(path, f"wrong magic: expected {_HAIR_MAGIC!r}, received {bytes(data[:4])!r}")
    if size < _HAIR_HEADER.itemsize:
        raise HairFileError(path, f"truncated header: {size} bytes, expected {_HAIR_HEADER.itemsize}")
    h = np.frombuffer(data, _HAIR_HEADER, 1)[0]
    hairs, points, flags = int(h["hairs"]), int(h["points"]), int(h["flags"])
    if not flags & _HAIR_POINTS:
        raise HairFileError(path, f"has no points array (flags {flags:#07b}, bit 1 clear)")
    per_point = 12 + 4 * bool(flags & _HAIR_THICKNESS) + 4 * bool(flags & _HAIR_TRANSPARENCY)
    per_point += 12 * bool(flags & _HAIR_COLOR)
    expected = _HAIR_HEADER.itemsize + 2 * hairs * bool(flags & _HAIR_SEGMENTS) + per_point * points
    if size < expected:
        raise HairFileError(
            path,
            f"truncated: {hairs} hairs, {points} points with flags {flags:#07b} need {expected} bytes, file has {size}",
        )
    if size > expected:
        raise HairFileError(
            path, f"inconsistent counts: {size - expected} bytes beyond the {hairs} hairs and {points} points declared"
        )
    offset = _HAIR_HEADER.itemsize
    if flags & _HAIR_SEGMENTS:
        segments = np.frombuffer(data, "<u2", hairs, offset).astype(np.int64)
        offset += 2 * hairs
        source = "its segments array"
    else:
        segments = np.full(hairs, int(h["segments"]), dtype=np.int64)
        source = f"default segments {int(h['segments'])}"
    declared = int((segments + 1).sum())
    if declared != points:
        raise HairFileError(
            path,
            f"inconsistent counts: header says {hairs} hairs and {points} points, {source} gives {declared} points",
        )
    xyz = np.frombuffer(data, "<f4", 3 * points, offset).reshape(points, 3)
    finite = np.isfinite(xyz).all(axis=1)
    if not finite.all():
        bad = int(np.flatnonzero(~finite)[0])
        hair = int(np.searchsorted(np.cumsum(segments + 1), bad, side="right"))
        raise HairFileError(path, f"hair {hair} has non-finite coordinates (point {bad})")
    # Thickness, transparency and colour follow; the size check above has accounted for them.
    ends = np.cumsum(segments + 1)
    return [xyz[e - n : e].astype(np.float32) for n, e in zip(segments + 1, ends) if n >= 2]


def _parse_npz(path: Path, data: bytes) -> Strands:
    if data[:4] != _NPZ_MAGIC:
        raise HairFileError(path, f"wrong magic: expected a zip archive ({_NPZ_MAGIC!r}), received {bytes(data[:4])!r}")
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            missing = [k for k in ("format_version", "positions", "style") if k not in z.files]
            if missing:
                raise HairFileError(path, f"missing keys {missing} (has {sorted(z.files)})")
            arrays = {k: z[k] for k in z.files}
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
        raise HairFileError(path, f"unreadable npz archive (truncated or corrupt): {_one_line(exc)}") from None
    version = arrays["format_version"]
    if version.shape != () or not np.issubdtype(version.dtype, np.integer) or int(version) != FORMAT_VERSION:
        raise HairFileError(path, f"unsupported format_version {version!r}; expected {FORMAT_VERSION}")
    positions, style = arrays["positions"], arrays["style"]
    if positions.dtype != np.float32:
        raise HairFileError(path, f"positions must be float32, received {positions.dtype}")
    if style.shape != () or style.dtype.kind != "U":
        raise HairFileError(path, f"style must be a string, received {style.dtype} of shape {style.shape}")
    twist_gap = arrays.get("twist_gap")
    if twist_gap is not None and (twist_gap.shape != () or not np.issubdtype(twist_gap.dtype, np.integer)):
        raise HairFileError(
            path, f"twist_gap must be an integer, received {twist_gap.dtype} of shape {twist_gap.shape}"
        )
    try:
        return Strands(positions, style=str(style), twist_gap=None if twist_gap is None else int(twist_gap))
    except InvalidStrands as exc:
        raise HairFileError(path, _one_line(exc)) from None


# ---------------------------------------------------------------------------------------------------------
# Writers: Strands -> an open binary file.
def _write_usc_data(f: BinaryIO, strands: Strands) -> None:
    s, n, _ = strands.positions.shape
    record = np.zeros(s, dtype=[("n", "<i4"), ("xyz", "<f4", (n, 3))])
    record["n"], record["xyz"] = n, strands.positions
    f.write(np.int32(s).astype("<i4").tobytes())
    f.write(record.tobytes())


def _write_cy_hair(f: BinaryIO, strands: Strands) -> None:
    s, n, _ = strands.positions.shape
    header = np.zeros(1, dtype=_HAIR_HEADER)
    header["magic"], header["hairs"], header["points"] = _HAIR_MAGIC, s, s * n
    header["flags"], header["segments"] = _HAIR_SEGMENTS | _HAIR_POINTS, n - 1
    header["thickness"], header["transparency"], header["color"] = 1.0, 0.0, (0.25, 0.17, 0.1)
    header["info"] = f"hairbot {strands.style}".encode("ascii", "replace")[:88]
    f.write(header.tobytes())
    f.write(np.full(s, n - 1, dtype="<u2").tobytes())
    f.write(strands.positions.astype("<f4").tobytes())


def _write_npz(f: BinaryIO, strands: Strands) -> None:
    extra = {} if strands.twist_gap is None else {"twist_gap": np.int64(strands.twist_gap)}
    np.savez(
        f, format_version=np.int64(FORMAT_VERSION), positions=strands.positions, style=np.str_(strands.style), **extra
    )


# ---------------------------------------------------------------------------------------------------------
def _suffix(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise HairFileError(path, f"unknown hair file suffix {path.suffix!r}; expected one of {', '.join(SUFFIXES)}")
    return suffix


def _read_bytes(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except OSError as exc:
        raise HairFileError(path, f"cannot read: {exc.strerror or _one_line(exc)}") from None


def _checked_transform(transform: np.ndarray) -> np.ndarray:
    m = np.asarray(transform, dtype=np.float64)
    if m.shape != (4, 4) or not np.isfinite(m).all() or not np.allclose(m[3], [0.0, 0.0, 0.0, 1.0]):
        raise ConfigError(
            f"transform must be a finite 4x4 homogeneous matrix (last row 0 0 0 1), received {m.tolist()}"
        )
    return m


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__
