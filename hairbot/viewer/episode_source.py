"""A closed-loop episode folder (`hairbot demo --out`) as frames: the goal, the initial (messed) state with the
messing strokes, then one frame per step with the executed stroke and, beside it, the planner's predicted
next state; the relative error per step is the source's curve.

episode.json holds the strokes, errors and settings but no hair. The hair comes from EPISODE_STRANDS
(strands.npz in the folder: goal [S, N, 3], initial [S, N, 3], steps [T, S, N, 3], optionally predicted
[T, S, N, 3], m, head frame; `save_episode_strands` writes it from an `EpisodeResult`) when it is there;
without it every frame shows the hairstyle's procedural (neat, unsettled) shape grown from the episode's
settings, and says so.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from hairbot.errors import HairbotError
from hairbot.viewer.errors import ViewerError
from hairbot.viewer.source import Frame, FrameList, read_json

EPISODE_STRANDS = "strands.npz"
"""Optional hair of an episode folder (module docstring)."""


def save_episode_strands(result, folder: str | Path) -> Path:
    """Write EPISODE_STRANDS for an episode result (`hairbot.planning.EpisodeResult`: goal_strands,
    initial_strands, steps[k].strands and steps[k].plan.predicted_strands) into `folder`; predicted is left out
    when the planner's model predicts no strands. -> the file's path."""
    path = Path(folder) / EPISODE_STRANDS
    steps = [np.asarray(s.strands, np.float32) for s in result.steps]
    goal = np.asarray(result.goal_strands, np.float32)
    data = {
        "goal": goal,
        "initial": np.asarray(result.initial_strands, np.float32),
        "steps": np.stack(steps) if steps else np.zeros((0, *goal.shape), np.float32),
    }
    predicted = [getattr(s.plan, "predicted_strands", None) for s in result.steps]
    if steps and all(p is not None for p in predicted):
        data["predicted"] = np.stack([np.asarray(p, np.float32) for p in predicted])
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, **data)
    return path


def _strokes(docs: object, where: str) -> list:
    from hairbot.stroke import Stroke

    if not isinstance(docs, list):
        return []
    try:
        return [Stroke.from_json(d, source=f"{where}[{k}]") for k, d in enumerate(docs)]
    except HairbotError as exc:
        raise ViewerError(f"{where}: {exc}") from None


def _load_strands(path: Path, steps: int) -> dict[str, np.ndarray]:
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: np.asarray(z[k], dtype=np.float32) for k in z.files}
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise ViewerError(f"{path}: not a readable .npz ({exc})") from None
    missing = [k for k in ("goal", "initial", "steps") if k not in data]
    if missing:
        raise ViewerError(f"{path}: expected entries goal, initial, steps; missing {missing}")
    shape = data["goal"].shape
    if data["steps"].shape[1:] != shape or len(data["steps"]) < steps:
        raise ViewerError(f"{path}: steps: expected [{steps}, *{shape}], found {data['steps'].shape}")
    return data


def _neat_hair(settings: dict) -> np.ndarray:
    from hairbot.hair.styles import make_hairstyle

    try:
        hair = make_hairstyle(
            str(settings["style"]), num_strands=int(settings["strands"]), num_vertices=int(settings["vertices"])
        )
    except (KeyError, TypeError, ValueError, HairbotError) as exc:
        raise ViewerError(f"episode.json settings: cannot grow the hairstyle ({exc})") from None
    return hair.positions


def open_episode(folder: Path) -> FrameList:
    """The frames of an episode folder (module docstring)."""
    folder = Path(folder)
    doc = read_json(folder / "episode.json")
    if not isinstance(doc, dict) or "relative_error" not in doc:
        raise ViewerError(f"{folder / 'episode.json'}: expected a `hairbot demo` episode (relative_error, strokes)")
    errors = np.asarray(doc.get("relative_error", []), dtype=np.float64).reshape(-1)
    strokes = _strokes(doc.get("strokes"), "episode.json strokes")
    mess = tuple(_strokes(doc.get("mess_strokes"), "episode.json mess_strokes"))
    plans = doc.get("plans") if isinstance(doc.get("plans"), list) else []
    settings = doc.get("settings") if isinstance(doc.get("settings"), dict) else {}
    steps = len(strokes)
    if (folder / EPISODE_STRANDS).is_file():
        hair = _load_strands(folder / EPISODE_STRANDS, steps)
        goal, initial, after = hair["goal"], hair["initial"], list(hair["steps"][:steps])
        predicted = list(hair["predicted"][:steps]) if "predicted" in hair else [None] * steps
        note = ""
    else:
        goal = initial = _neat_hair(settings)
        after, predicted = [goal] * steps, [None] * steps
        note = f"\n\n_{EPISODE_STRANDS} is absent: the hair is the style's neat procedural shape in every frame._"
    threshold = doc.get("threshold")

    def error(k: int) -> str:
        return f"relative error {errors[k]:.3f}" if k < len(errors) else "relative error ?"

    frames = [
        Frame(label="goal: the neat hairstyle", strands=goal, reference=goal, text=f"threshold {threshold}" + note),
        Frame(
            label=f"initial: messed by {len(mess)} stroke(s), {error(0)}",
            strands=initial,
            reference=goal,
            other_strokes=mess,
            text=note.strip(),
        ),
    ]
    for k, stroke in enumerate(strokes):
        plan = plans[k] if k < len(plans) and isinstance(plans[k], dict) else {}
        rows = [f"- {name}: {value:.4g}" for name, value in (plan.get("params") or {}).items()]
        for key in ("predicted_cost_m", "trajectory_s", "checks_passed", "executed"):
            if key in plan:
                rows.append(f"- {key}: {plan[key]}")
        frames.append(
            Frame(
                label=f"step {k + 1}: {error(k + 1)}",
                strands=after[k],
                reference=goal,
                beside=predicted[k],
                beside_label="predicted by the planner" if predicted[k] is not None else "",
                stroke=stroke,
                tool_t_s=stroke.duration_s,
                text="\n".join(rows) + note,
            )
        )
    verdict = "success" if doc.get("success") else f"stopped: {doc.get('stopped', '?')}"
    title = f"episode: {doc.get('style', '?')}, {doc.get('case', '?')} case, {steps} step(s), {verdict}"
    curve = ("relative error", np.concatenate([[np.nan], errors])) if len(errors) else None
    return FrameList(kind="episode", path=folder, title=title, frames=frames, curve=curve)
