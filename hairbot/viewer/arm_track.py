"""Arm tracks as frames: an execution log of the real-arm path (JSON lines) or a planned trajectory (`hairbot
execute --json`). Each frame puts the arm at one configuration; the source's `arm_track` (every
configuration) is drawn as the comb tip's world path.

Execution log, one JSON object per line with `t` (s). The executors' run log (`kind` on every line) gives the
samples from its `state` lines (measured q [6] rad), else its `command` lines (streamed targets), else its
`plan` line (t [T], q [T][6]); its `call`, `check` and `stop` lines are listed as events with the nearest
frame. A line without `kind` but with `q` [6] rad is a sample; any other line is an event. Blank lines are
skipped. A log with no samples yet is a single frame of the home pose that says so.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from hairbot.viewer.errors import ViewerError
from hairbot.viewer.source import Frame, FrameList, read_json

MAX_TRACK_FRAMES = 240
"""Most frames of a track: a longer one shows every k-th sample (the path keeps them all)."""


def _frames(t: np.ndarray, q: np.ndarray, what: str, events: list[tuple[float, str]]) -> list[Frame]:
    if len(q) == 0:
        return [Frame(label=f"{what}: no arm samples yet (home pose)", text=_events_text(events))]
    stride = max(1, int(np.ceil(len(q) / MAX_TRACK_FRAMES)))
    picks = list(range(0, len(q), stride))
    if picks[-1] != len(q) - 1:
        picks.append(len(q) - 1)
    frames = []
    for n, k in enumerate(picks):
        t_next = t[picks[n + 1]] if n + 1 < len(picks) else np.inf
        near = [e for e in events if t[k] <= e[0] < t_next]
        text = "- q (deg): " + ", ".join(f"{v:.1f}" for v in np.degrees(q[k])) + _events_text(near)
        frames.append(Frame(label=f"{what}: t = {t[k]:.2f} s (sample {k + 1} of {len(q)})", arm_q=q[k], text=text))
    return frames


def _events_text(events: list[tuple[float, str]]) -> str:
    return "".join(f"\n- {t:.2f} s: {message}" for t, message in events)


def _track(t: list, q: list, where: str) -> tuple[np.ndarray, np.ndarray]:
    try:
        t_arr = np.asarray(t, dtype=np.float64).reshape(-1)
        q_arr = np.asarray(q, dtype=np.float64).reshape(len(t_arr), 6) if len(t_arr) else np.zeros((0, 6))
    except (TypeError, ValueError):
        raise ViewerError(f"{where}: expected t [T] s and q [T][6] rad") from None
    if not (np.isfinite(t_arr).all() and np.isfinite(q_arr).all()):
        raise ViewerError(f"{where}: t or q holds non-finite values")
    return t_arr, q_arr


def open_execution_log(path: Path) -> FrameList:
    """The frames of an execution log (module docstring)."""
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except OSError as exc:
        raise ViewerError(f"{path}: cannot read it ({exc.strerror or exc})") from None
    tracks: dict[str, tuple[list, list]] = {"state": ([], []), "command": ([], []), "plan": ([], [])}
    events: list[tuple[float, str]] = []
    title = ""
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            record = json.loads(line)
        except json.JSONDecodeError as exc:
            raise ViewerError(f"{path}:{number}: not a JSON object ({exc.msg})") from None
        if not isinstance(record, dict):
            raise ViewerError(f"{path}:{number}: expected a JSON object, found {type(record).__name__}")
        kind = record.get("kind", "state" if "q" in record else "event")
        t_line = record.get("t")
        t_line = float(t_line) if isinstance(t_line, (int, float)) else 0.0
        if kind in ("state", "command") and isinstance(record.get("q"), list):
            tracks[kind][0].append(t_line)
            tracks[kind][1].append(record["q"])
        elif kind == "plan" and isinstance(record.get("q"), list):
            t_plan = record.get("t") if isinstance(record.get("t"), list) else list(range(len(record["q"])))
            tracks["plan"] = (list(t_plan), list(record["q"]))
        elif kind == "header":
            title = f" ({record.get('executor', '?')}, {record.get('created_utc', '')})"
        elif kind not in ("config", "calibration"):
            fields = {k: v for k, v in record.items() if k not in ("t", "kind")}
            message = record.get("event") or f"{kind}: " + ", ".join(f"{k}={v}" for k, v in fields.items())
            events.append((t_line, str(message)[:200]))
    what, (t, q) = next(((k, v) for k, v in tracks.items() if v[1]), ("state", ([], [])))
    t_arr, q_arr = _track(t, q, str(path))
    return FrameList(
        kind="execution log",
        path=path,
        title=f"execution log {path.name}{title}: {len(q_arr)} {what} samples",
        frames=_frames(t_arr, q_arr, {"state": "executed", "command": "commanded", "plan": "planned"}[what], events),
        arm_track=q_arr if len(q_arr) else None,
    )


def _plan_stroke(where: object, plan: Path):
    """The plan's stroke (its `stroke` names the stroke file, relative to the working folder or the plan's),
    or None where that file is gone."""
    from hairbot.errors import HairbotError
    from hairbot.stroke import Stroke

    if not isinstance(where, str):
        return None
    for candidate in (Path(where), plan.parent / where):
        if candidate.is_file():
            try:
                return Stroke.load(candidate)
            except HairbotError:
                return None
    return None


def open_arm_plan(path: Path) -> FrameList:
    """The frames of a `hairbot execute --json` plan (t, q; the checks listed on the first frame; its stroke's
    tip path where the stroke file is still there)."""
    path = Path(path)
    doc = read_json(path)
    t, q = _track(doc.get("t", []), doc.get("q", []), str(path))
    checks = doc.get("checks") if isinstance(doc.get("checks"), list) else []
    failed = [c.get("rule", "?") for c in checks if isinstance(c, dict) and c.get("passed") is False]
    verdict = "passed" if doc.get("passed") else f"failed: {', '.join(failed) or '?'}"
    frames = _frames(t, q, "planned", [(0.0, f"checks {verdict}")])
    stroke = _plan_stroke(doc.get("stroke"), path)
    if stroke is not None:
        frames = [replace(f, stroke=stroke) for f in frames]
    return FrameList(
        kind="arm plan",
        path=path,
        title=f"plan {path.name}: {len(q)} samples, {float(t[-1]) if len(t) else 0.0:.2f} s, checks {verdict}",
        frames=frames,
        arm_track=q if len(q) else None,
    )
