"""A `hairbot sim` output folder as two frames: the initial hair with the comb at the stroke's start, and the
final hair (after the stroke and the settle) with the comb at its end, coloured by displacement from the
initial hair, which is also drawn beside it. The stroke's tip path and summary.json's checks are shown.
A `hairbot execute --sim --out` folder (hair_before.npz, hair_after.npz; no stroke file) reads the same way."""

from __future__ import annotations

from pathlib import Path

from hairbot.errors import HairbotError
from hairbot.viewer.errors import ViewerError
from hairbot.viewer.source import Frame, FrameList, read_json

SIM_FILES = (("initial.npz", "final.npz"), ("hair_before.npz", "hair_after.npz"))
"""(before, after) hair file names of a sim folder: `hairbot sim --out`, `hairbot execute --sim --out`."""


def sim_files(folder: Path) -> tuple[Path, Path] | None:
    """The (before, after) hair files of `folder`, or None if it has neither pair."""
    for before, after in SIM_FILES:
        if (folder / before).is_file() and (folder / after).is_file():
            return folder / before, folder / after
    return None


def _strands(path: Path):
    from hairbot.hair.io import load_hair

    try:
        return load_hair(path).positions
    except HairbotError as exc:
        raise ViewerError(str(exc)) from None


def _summary_text(summary: dict) -> str:
    """summary.json's scalar entries as a markdown list."""
    rows = [f"- {k}: {v:.4g}" if isinstance(v, float) else f"- {k}: {v}" for k, v in summary.items()]
    return "\n".join(r for r, v in zip(rows, summary.values()) if isinstance(v, (int, float, str, bool)))


def open_sim_run(folder: Path) -> FrameList:
    """The frames of a `hairbot sim --out` folder (initial.npz, final.npz; stroke.json and summary.json when
    present) or of a `hairbot execute --sim --out` folder."""
    from hairbot.stroke import Stroke

    folder = Path(folder)
    files = sim_files(folder)
    if files is None:
        raise ViewerError(f"{folder}: expected {' and '.join(SIM_FILES[0])} (or {' and '.join(SIM_FILES[1])})")
    initial, final = _strands(files[0]), _strands(files[1])
    if initial.shape != final.shape:
        raise ViewerError(f"{folder}: {files[0].name} is {initial.shape} but {files[1].name} is {final.shape}")
    stroke = None
    if (folder / "stroke.json").is_file():
        try:
            stroke = Stroke.load(folder / "stroke.json")
        except HairbotError as exc:
            raise ViewerError(f"{folder / 'stroke.json'}: {exc}") from None
    summary = read_json(folder / "summary.json") if (folder / "summary.json").is_file() else {}
    summary = summary if isinstance(summary, dict) else {}
    text = _summary_text(summary)
    end = stroke.duration_s if stroke is not None else None
    frames = [
        Frame(
            label="initial: t = 0 s",
            strands=initial,
            reference=initial,
            stroke=stroke,
            tool_t_s=0.0 if stroke is not None else None,
            text=text,
        ),
        Frame(
            label="final: after the stroke and the settle",
            strands=final,
            reference=initial,
            beside=initial,
            beside_label="initial",
            stroke=stroke,
            tool_t_s=end,
            text=text,
        ),
    ]
    title = f"hairbot sim: {summary.get('style', folder.name)}, {initial.shape[0]} x {initial.shape[1]}"
    return FrameList(kind="sim run", path=folder, title=title, frames=frames)
