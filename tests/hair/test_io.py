"""Hair files: exact round trips, every .hair array combination, USC empty strands, corrupt files, atomic writes.

The .hair and .data files here are built byte by byte from the format descriptions (not by hairbot's writers),
so the readers are checked against the formats, not against themselves.
"""

from __future__ import annotations

import itertools
import os
import struct

import numpy as np
import pytest

from hairbot.errors import ConfigError, HairFileError
from hairbot.hair.io import (
    Y_UP_TO_HEAD_AXES,
    load_hair,
    save_hair,
    similarity_transform,
)
from hairbot.hair.strands import Strands


def sample_strands(s: int = 7, n: int = 9, seed: int = 0) -> Strands:
    rng = np.random.default_rng(seed)
    steps = rng.normal(size=(s, n, 3)).astype(np.float32) * 0.004
    return Strands(np.cumsum(steps, axis=1) + rng.normal(size=(s, 1, 3)) * 0.05, style="wavy_medium", twist_gap=23)


def usc_bytes(polylines: list[np.ndarray]) -> bytes:
    out = struct.pack("<i", len(polylines))
    for p in polylines:
        out += struct.pack("<i", len(p)) + np.asarray(p, "<f4").tobytes()
    return out


def cy_hair_bytes(polylines: list[np.ndarray], flags: int, default_segments: int = 0) -> bytes:
    """A Cem Yuksel .hair file with the arrays `flags` names (thickness, transparency, colour filled in)."""
    points = np.concatenate(polylines).astype("<f4")
    header = b"HAIR" + struct.pack("<IIII", len(polylines), len(points), flags, default_segments)
    header += struct.pack("<ff", 0.1, 0.2) + struct.pack("<fff", 0.3, 0.4, 0.5) + b"test".ljust(88, b"\0")
    assert len(header) == 128
    body = b""
    if flags & 1:
        body += np.array([len(p) - 1 for p in polylines], "<u2").tobytes()
    if flags & 2:
        body += points.tobytes()
    if flags & 4:
        body += np.linspace(1, 2, len(points), dtype="<f4").tobytes()
    if flags & 8:
        body += np.linspace(0, 1, len(points), dtype="<f4").tobytes()
    if flags & 16:
        body += np.full((len(points), 3), 0.7, "<f4").tobytes()
    return header + body


# ---------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("suffix", [".data", ".hair", ".npz"])
def test_round_trip_is_exact(tmp_path, suffix):
    s = sample_strands()
    path = tmp_path / f"style_a{suffix}"
    save_hair(s, path)
    back = load_hair(path)
    np.testing.assert_array_equal(back.positions, s.positions)  # float32 bit for bit
    assert back.positions.dtype == np.float32
    if suffix == ".npz":
        assert (back.style, back.twist_gap) == ("wavy_medium", 23)
    else:
        assert (back.style, back.twist_gap) == ("style_a", None)
    assert [p.name for p in tmp_path.iterdir()] == [path.name]  # no temporary file left behind


def test_npz_without_twist_gap_round_trips(tmp_path):
    s = Strands(sample_strands().positions)
    save_hair(s, tmp_path / "a.npz")
    back = load_hair(tmp_path / "a.npz")
    assert (back.style, back.twist_gap) == ("", None)


def test_our_hair_writer_follows_the_format(tmp_path):
    s = sample_strands(s=3, n=5)
    save_hair(s, tmp_path / "a.hair")
    data = (tmp_path / "a.hair").read_bytes()
    assert data[:4] == b"HAIR"
    hairs, points, flags, default_segments = struct.unpack("<IIII", data[4:20])
    assert (hairs, points, flags, default_segments) == (3, 15, 0b11, 4)
    assert np.frombuffer(data, "<u2", 3, 128).tolist() == [4, 4, 4]
    np.testing.assert_array_equal(np.frombuffer(data, "<f4", 45, 134).reshape(3, 5, 3), s.positions)
    assert len(data) == 128 + 6 + 180


@pytest.mark.parametrize("segments, thickness, transparency, color", list(itertools.product([False, True], repeat=4)))
def test_hair_reads_every_array_combination(tmp_path, segments, thickness, transparency, color):
    flags = 2 | segments * 1 | thickness * 4 | transparency * 8 | color * 16
    rng = np.random.default_rng(flags)
    counts = [6, 3, 8, 1, 5] if segments else [6] * 4  # without a segments array all share the default
    lines = [np.cumsum(rng.normal(size=(c, 3)), axis=0).astype(np.float32) * 0.01 for c in counts]
    path = tmp_path / "c.hair"
    path.write_bytes(cy_hair_bytes(lines, flags, default_segments=5))
    back = load_hair(path, num_vertices=None)
    kept = [p for p in lines if len(p) >= 2]  # one-point hairs hold no strand
    if segments:  # varying counts: every strand resampled to the largest count, exactly as from the polylines
        np.testing.assert_array_equal(back.positions, Strands.from_polylines(kept, 8).positions)
    else:
        np.testing.assert_array_equal(back.positions, np.stack(lines))


def test_usc_data_drops_one_vertex_strands(tmp_path):
    rng = np.random.default_rng(0)
    a, b = (np.cumsum(rng.normal(size=(4, 3)), axis=0).astype(np.float32) for _ in range(2))
    path = tmp_path / "strands00001.data"
    path.write_bytes(usc_bytes([a, np.zeros((1, 3)), b, np.zeros((0, 3))]))
    back = load_hair(path)
    np.testing.assert_array_equal(back.positions, np.stack([a, b]))


def test_usc_data_with_varying_counts_resamples(tmp_path):
    rng = np.random.default_rng(1)
    lines = [np.cumsum(rng.normal(size=(n, 3)), axis=0).astype(np.float32) * 0.01 for n in (12, 30, 7)]
    (tmp_path / "v.data").write_bytes(usc_bytes(lines))
    assert load_hair(tmp_path / "v.data").positions.shape == (3, 30, 3)
    assert load_hair(tmp_path / "v.data", num_vertices=16).positions.shape == (3, 16, 3)


def test_transform_maps_usc_axes_to_the_head_frame(tmp_path):
    up_and_face = np.array([[0.0, 1.6, 0.0], [0.0, 1.7, 0.1]], np.float32)  # USC: y up, face toward +z
    (tmp_path / "u.data").write_bytes(usc_bytes([up_and_face]))
    t = similarity_transform(rotation=Y_UP_TO_HEAD_AXES, translation=[0.0, 0.0, -1.7])
    back = load_hair(tmp_path / "u.data", transform=t)
    np.testing.assert_allclose(back.positions[0], [[0, 0, -0.1], [0, 0.1, 0.0]], atol=1e-6)
    assert np.isclose(np.linalg.det(Y_UP_TO_HEAD_AXES), 1.0)
    scaled = load_hair(tmp_path / "u.data", transform=similarity_transform(scale=0.5))
    np.testing.assert_allclose(scaled.positions, 0.5 * up_and_face[None], atol=1e-7)
    with pytest.raises(ConfigError, match="4x4"):
        load_hair(tmp_path / "u.data", transform=np.eye(3))
    with pytest.raises(ConfigError, match="proper rotation"):
        similarity_transform(rotation=np.diag([1.0, 1.0, -1.0]))


# ---------------------------------------------------------------------------------------------------------
# Corrupt files: one line, naming the file, nothing returned.
def good_bytes(suffix: str, tmp_path) -> bytes:
    save_hair(sample_strands(), tmp_path / f"good{suffix}")
    return (tmp_path / f"good{suffix}").read_bytes()


def with_nan(suffix: str, data: bytes) -> bytes:
    b = bytearray(data)
    offset = {".data": 8, ".hair": 128 + 2 * 7}[suffix]  # first float of the first point
    b[offset : offset + 4] = struct.pack("<f", float("nan"))
    return bytes(b)


CORRUPTIONS = {
    ".data": {
        "truncated": (lambda d: d[:-5], "truncated"),
        "truncated header": (lambda d: d[:2], "truncated"),
        "NaN": (lambda d: with_nan(".data", d), "non-finite"),
        "count too large": (lambda d: struct.pack("<i", 8) + d[4:], "truncated"),
        "count too small": (lambda d: struct.pack("<i", 6) + d[4:], "inconsistent counts"),
        "negative count": (lambda d: struct.pack("<i", -1) + d[4:], "negative"),
        "negative vertices": (lambda d: d[:4] + struct.pack("<i", -9) + d[8:], "negative vertex count"),
    },
    ".hair": {
        "truncated": (lambda d: d[:-1], "truncated"),
        "truncated header": (lambda d: d[:60], "truncated header"),
        "wrong magic": (lambda d: b"HIAR" + d[4:], "wrong magic"),
        "NaN": (lambda d: with_nan(".hair", d), "non-finite"),
        "hair count": (lambda d: d[:4] + struct.pack("<I", 6) + d[8:], "inconsistent counts"),
        "10 hairs": (
            lambda d: d[:4] + struct.pack("<I", 10) + d[8:142] + np.full(3, 8, "<u2").tobytes() + d[142:],
            "header says 10 hairs and 63 points, its segments array gives 90 points",
        ),
        "segments sum": (lambda d: d[:128] + struct.pack("<H", 3) + d[130:], "inconsistent counts"),
        "trailing bytes": (lambda d: d + b"\0" * 12, "inconsistent counts"),
        "no points": (lambda d: d[:12] + struct.pack("<I", 1) + d[16:], "no points array"),
    },
    ".npz": {
        "truncated": (lambda d: d[: len(d) // 2], "truncated or corrupt"),
        "wrong magic": (lambda d: b"XX" + d[2:], "wrong magic"),
    },
}


@pytest.mark.parametrize("suffix, case", [(s, c) for s, cases in CORRUPTIONS.items() for c in cases])
def test_corrupt_files_raise_one_line_naming_the_file(tmp_path, suffix, case):
    corrupt, words = CORRUPTIONS[suffix][case]
    path = tmp_path / f"bad{suffix}"
    path.write_bytes(corrupt(good_bytes(suffix, tmp_path)))
    with pytest.raises(HairFileError) as info:
        load_hair(path)
    message = str(info.value)
    assert str(path) in message and words in message, message
    assert "\n" not in message
    assert info.value.path == str(path)


def test_npz_with_nan_or_missing_keys_or_wrong_version_raises(tmp_path):
    p = sample_strands().positions.copy()
    p[3, 4, 1] = np.nan
    cases = {
        "nan.npz": (dict(format_version=np.int64(1), positions=p, style=np.str_("x")), "strand 3 has non-finite"),
        "keys.npz": (dict(format_version=np.int64(1), positions=p), "missing keys ['style']"),
        "version.npz": (dict(format_version=np.int64(7), positions=p, style=np.str_("x")), "format_version"),
        "dtype.npz": (dict(format_version=np.int64(1), positions=p.astype(np.float64), style=np.str_("x")), "float32"),
    }
    for name, (arrays, words) in cases.items():
        with open(tmp_path / name, "wb") as f:
            np.savez(f, **arrays)
        with pytest.raises(HairFileError) as info:
            load_hair(tmp_path / name)
        assert words in str(info.value) and name in str(info.value)


def test_zero_length_strand_in_a_file_raises(tmp_path):
    (tmp_path / "z.data").write_bytes(usc_bytes([np.ones((5, 3), np.float32), np.cumsum(np.ones((5, 3)), 0)]))
    with pytest.raises(HairFileError, match="zero length"):
        load_hair(tmp_path / "z.data")


def test_missing_file_unknown_suffix_and_empty_file(tmp_path):
    with pytest.raises(HairFileError, match="cannot read"):
        load_hair(tmp_path / "nope.hair")
    with pytest.raises(HairFileError, match="unknown hair file suffix"):
        load_hair(tmp_path / "a.obj")
    with pytest.raises(HairFileError, match="unknown hair file suffix"):
        save_hair(sample_strands(), tmp_path / "a.obj")
    (tmp_path / "empty.data").write_bytes(usc_bytes([np.zeros((1, 3))]))
    with pytest.raises(HairFileError, match="no strand with 2 or more vertices"):
        load_hair(tmp_path / "empty.data")


def test_a_failed_write_leaves_the_old_file_intact(tmp_path, monkeypatch):
    path = tmp_path / "keep.npz"
    save_hair(sample_strands(seed=0), path)
    before = path.read_bytes()

    def broken_savez(f, **arrays):
        f.write(b"PK\x03\x04partial")
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez", broken_savez)
    with pytest.raises(OSError, match="disk full"):
        save_hair(sample_strands(seed=1), path)
    assert path.read_bytes() == before
    assert os.listdir(tmp_path) == ["keep.npz"]
