"""On-disk layout of a combing dataset: a manifest, one zarr shard per work unit, a report.

    DIR/
      dataset.json            manifest: format, version, the full GenerateConfig, the unit names (in order),
                              the code version that started it (written first; a resume must match its config)
      report.json             filter and rejection statistics of the complete shards (`dataset_info`) and the
                              last run's timing; rewritten at the end of every run
      shards/
        <style>-<unit:04d>.zarr        one complete work unit (zarr v3 group)
        .<name>.tmp-<host>-<pid>/      a shard being written; renamed to <name>.zarr when complete

A shard is written under its temporary name and renamed into place (an atomic directory rename) only after
every array and the attributes are on disk (files fsync'ed), so a killed run never leaves a half shard under a
final name; a rerun treats every `<name>.zarr` as done and removes stale temporaries of the units it redoes.

Shard group (`S` strands, `N` vertices, `M` states, `T` candidate transitions, `E` strokes, `W` worlds,
`L` steps + 1, `K` key poses, grid `X, Y, Z`); every array zstd-compressed with checksums:

    attrs                  format, version, unit {name, style, split, index, first_motion, motions}, seed,
                           sim (SimConfig), settled_s (how long the hair settled under gravity before the
                           first stroke, s; 0: it starts from hair/rest), code_version, device, robot (the
                           planner's PlanConfig, T_head_base), stats (counts, filtered per criterion, rejected
                           strokes per reason), filter_names, strokes [E] (sampled parameters, world, motion
                           index, rejected candidates' reasons)
    hair/rest              [S, N, 3] float32 m   the style's rest strands (head frame), the solver's rest shape
    states/occupancy       [M, X, Y, Z] bool     HairState occupancy, one chunk per state
    states/orientation     [M, X, Y, Z, 3] f16   HairState orientation (unit, canonical sign; 0 unoccupied)
    states/displacement    [M, S, N, 3] f16 m    strands = hair/rest + displacement (zeros compress away)
    states/world, stroke, boundary, step [M] int32   where and when it was recorded (row 0: the start state,
                                                      world -1, stroke -1: hair/rest, or where settled_s > 0
                                                      the settled hair)
    states/valid           [M] bool              finite (not diverged); grids of invalid states are empty
    states/stretch         [M] f32               largest relative segment-length change vs rest
    states/penetration_m   [M] f32               deepest free vertex inside the head
    transitions/before, after [T] int32          state rows
    transitions/world, stroke, first_segment, last_segment [T] int32
    transitions/step_start, step_stop, active_stop [T] int32   sub-motion steps; the comb is active until active_stop
    transitions/duration_s [T] f32               the tool's active time in the sub-motion
    transitions/key_tips, key_axes [T, K, 3] f32 K tool poses uniform in time over the sub-motion (head frame)
    transitions/max_force_n [T] f32, moved_strands, far_moved_strands [T] int32    filter inputs
    transitions/reason     [T] int8              0: kept; r > 0: removed by filter_names[r - 1]
    strokes/world, start_step, active_steps [E] int32;  strokes/tips, axes [E, P, 3] f32 (the sampled poses)
    tool/tip, tool/axis    [W, L, 3] f32         the comb pose at time k * dt in every world
    tool/active            [W, L] bool           the comb is in the scene during step k-1 -> k
    tool/force_n           [W, L] f32            |hair force on the comb| over step k-1 -> k

Nothing in a shard depends on when or by which worker it was written (no timestamps, host names or shard
assignment; it records the code version and the device), so a resumed or split run of the same code produces
byte-identical shards on the CPU.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
from collections import Counter
from pathlib import Path

import numpy as np
import zarr
from zarr.codecs import ZstdCodec

from hairbot.errors import HairbotError
from hairbot.files import atomic_write

FORMAT = "hairbot.data"
"""Manifest `format`."""
SHARD_FORMAT = "hairbot.data.shard"
"""Shard attribute `format`."""
VERSION = 1
"""Version of this layout (manifest and shards)."""
MANIFEST = "dataset.json"
REPORT = "report.json"
SHARDS = "shards"
_CODEC = ZstdCodec(level=5, checksum=True)


class DatasetError(HairbotError):
    """A dataset folder or one of its shards is missing, incomplete, corrupt or of another format."""

    def __init__(self, path: object, problem: str):
        self.path = str(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")


def shard_path(root: str | Path, name: str) -> Path:
    """Where the complete shard `name` lives."""
    return Path(root) / SHARDS / f"{name}.zarr"


def complete_shards(root: str | Path) -> dict[str, Path]:
    """Name -> path of every complete shard under root (temporaries excluded)."""
    folder = Path(root) / SHARDS
    if not folder.is_dir():
        return {}
    return {p.name[: -len(".zarr")]: p for p in sorted(folder.glob("*.zarr")) if not p.name.startswith(".")}


def write_json(path: str | Path, data: dict) -> None:
    """Write JSON atomically (`hairbot.files.atomic_write`), indented, keys sorted."""
    atomic_write(path, lambda f: f.write(json.dumps(data, indent=1, sort_keys=True).encode()))


def read_manifest(root: str | Path) -> dict:
    """The manifest of a dataset folder. Raises DatasetError when absent, unreadable or of another format."""
    path = Path(root) / MANIFEST
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise DatasetError(path, "no dataset manifest (not a dataset folder, or generation never started)") from None
    except (OSError, json.JSONDecodeError) as exc:
        raise DatasetError(path, f"unreadable manifest ({type(exc).__name__}: {exc})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT or data.get("version") != VERSION:
        found = (data.get("format"), data.get("version")) if isinstance(data, dict) else type(data).__name__
        raise DatasetError(path, f"expected format {FORMAT!r} version {VERSION}, found {found}")
    return data


class ShardWriter:
    """Writes one shard under a temporary name; `commit` renames it into place. Used as a context manager,
    an exception removes the temporary (a killed process leaves it; the next run removes it)."""

    def __init__(self, root: str | Path, name: str):
        self.final = shard_path(root, name)
        self.final.parent.mkdir(parents=True, exist_ok=True)
        for stale in self.final.parent.glob(f".{name}.tmp-*"):
            shutil.rmtree(stale, ignore_errors=True)
        self.tmp = self.final.parent / f".{name}.tmp-{socket.gethostname()}-{os.getpid()}"
        self.group = zarr.open_group(self.tmp, mode="w")

    def __enter__(self) -> "ShardWriter":
        return self

    def __exit__(self, kind, value, traceback) -> None:
        if kind is not None:
            self.abort()

    def create(
        self, name: str, shape: tuple[int, ...], dtype: str, chunks: tuple[int, ...] | None = None
    ) -> zarr.Array:
        """An empty array (filled with zeros / False) to write into piecewise."""
        return self.group.create_array(
            name, shape=shape, dtype=dtype, chunks=chunks or shape, compressors=_CODEC, fill_value=0
        )

    def write(self, name: str, data: np.ndarray, chunks: tuple[int, ...] | None = None) -> None:
        """A whole array at once (one chunk unless `chunks` is given)."""
        data = np.asarray(data)
        shape = data.shape if data.size else tuple(max(1, s) for s in data.shape)
        array = self.group.create_array(
            name, shape=data.shape, dtype=data.dtype, chunks=chunks or shape, compressors=_CODEC, fill_value=0
        )
        if data.size:
            array[...] = data

    def commit(self, attrs: dict) -> Path:
        """Set the attributes, flush every file to disk, rename into place. -> the final path."""
        self.group.attrs.update(attrs)
        for folder, _, files in os.walk(self.tmp):
            for f in files:
                with open(os.path.join(folder, f), "rb") as handle:
                    os.fsync(handle.fileno())
        if self.final.exists():
            raise DatasetError(self.final, "shard already exists (two runs on the same unit?)")
        os.rename(self.tmp, self.final)
        return self.final

    def abort(self) -> None:
        shutil.rmtree(self.tmp, ignore_errors=True)


class Shard:
    """A complete shard, opened for reading. Every failure to read raises DatasetError naming the shard."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if not self.path.is_dir():
            raise DatasetError(
                self.path,
                "shard missing (generation incomplete: rerun `hairbot data generate` "
                "with the same arguments to resume)",
            )
        try:
            self.group = zarr.open_group(self.path, mode="r")
            self.attrs = dict(self.group.attrs)
        except Exception as exc:  # zarr raises many types for damaged metadata
            raise DatasetError(self.path, f"corrupt shard metadata ({type(exc).__name__}: {exc})") from None
        if self.attrs.get("format") != SHARD_FORMAT or self.attrs.get("version") != VERSION:
            raise DatasetError(
                self.path,
                f"expected a {SHARD_FORMAT!r} version {VERSION} shard, found attributes "
                f"format={self.attrs.get('format')!r} version={self.attrs.get('version')!r}",
            )

    def read(self, name: str, index: int | slice | tuple = slice(None)) -> np.ndarray:
        """Array `name` (e.g. "states/occupancy"), or part of it."""
        try:
            return np.asarray(self.group[name][index])
        except Exception as exc:  # missing array, truncated or garbled chunk (zstd checksum), bad metadata
            raise DatasetError(
                self.path, f"cannot read {name}[{_describe(index)}] ({type(exc).__name__}: {exc})"
            ) from None


def _describe(index: object) -> str:
    if isinstance(index, slice):
        return ":" if index == slice(None) else f"{index.start}:{index.stop}"
    return str(index)


def dataset_info(root: str | Path) -> dict:
    """Counts per style and split and filter statistics over the complete shards of a dataset.

    -> {"root", "units": {"expected", "complete", "missing": [names]}, "totals": {...}, "splits": {split: {...}},
        "styles": {style: {...}}}, each {...} holding: units, strokes, states, valid_states, candidates,
        transitions (kept), filtered {criterion: n}, rejected_strokes {reason: n}.
    """
    manifest = read_manifest(root)
    present = complete_shards(root)
    expected = list(manifest["units"])
    per_style: dict[str, Counter] = {}
    filtered: dict[str, Counter] = {}
    rejected: dict[str, Counter] = {}
    splits: dict[str, str] = {}
    for name in expected:
        if name not in present:
            continue
        attrs = Shard(present[name]).attrs
        style = attrs["unit"]["style"]
        splits[style] = attrs["unit"]["split"]
        stats = attrs["stats"]
        per_style.setdefault(style, Counter()).update({k: stats[k] for k in _COUNTS})
        per_style[style]["units"] += 1
        filtered.setdefault(style, Counter()).update(stats["filtered"])
        rejected.setdefault(style, Counter()).update(stats["rejected_strokes"])

    def entry(styles: list[str]) -> dict:
        out = {k: int(sum(per_style[s][k] for s in styles)) for k in ("units",) + _COUNTS}
        out["filtered"] = dict(sorted(sum((filtered[s] for s in styles), Counter()).items()))
        out["rejected_strokes"] = dict(sorted(sum((rejected[s] for s in styles), Counter()).items()))
        return out

    styles = sorted(per_style)
    return {
        "root": str(root),
        "units": {
            "expected": len(expected),
            "complete": sum(n in present for n in expected),
            "missing": [n for n in expected if n not in present],
        },
        "totals": entry(styles),
        "splits": {sp: entry([s for s in styles if splits[s] == sp]) for sp in sorted(set(splits.values()))},
        "styles": {s: {"split": splits[s], **entry([s])} for s in styles},
    }


_COUNTS = ("strokes", "states", "valid_states", "candidates", "transitions")
"""Integer counts every shard's stats carry."""
