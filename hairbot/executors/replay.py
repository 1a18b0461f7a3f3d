"""Replay a run log in the MuJoCo combing scene: what was commanded, what the arm reported, and pictures.

`replay_run(record)` walks the logged run through the scene kinematically (the arm and tool placed at each
logged configuration; no dynamics, no hair):

- per commanded target: the tool tip's signed distance to the head model (m) and the scene's contacts between
  the arm or tool and the head, its stand or the table (MuJoCo collision detection, pairs named);
- per reported state: the tracking error against the target sent last before it (max over joints, rad);
- `frames` evenly spaced instants, rendered from `camera` twice, at the commanded and at the reported
  configuration: a PNG strip (top row commanded, bottom row reported), with the time on each frame and the
  reason the run stopped in a title bar.

Headless rendering: MuJoCo's EGL (or OSMesa) back end; set MUJOCO_GL=egl before MuJoCo is imported.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hairbot.errors import ConfigError
from hairbot.executors.runlog import RunLogError, RunRecord


@dataclass(kw_only=True)
class ReplayConfig:
    """What `replay_run` renders."""

    frames: int = 8
    """Instants shown in the strip (evenly spaced over the commanded part of the run)."""
    camera: str = "side"
    """Scene camera: front | side | overview | wrist."""
    width: int = 240
    """Frame width, px."""
    height: int = 200
    """Frame height, px."""

    def validate(self) -> None:
        """Raise ConfigError unless every setting is in its range."""
        if not (1 <= self.frames <= 64):
            raise ConfigError(f"ReplayConfig.frames: expected 1..64, got {self.frames}")
        if not (32 <= self.width <= 2048 and 32 <= self.height <= 2048):
            raise ConfigError(f"ReplayConfig: expected a frame of 32..2048 px a side, got {self.width}x{self.height}")


@dataclass
class ReplayResult:
    """What the replay found. tip_clearance_m [K] per commanded target; tracking_error_rad [R] per report."""

    strip: np.ndarray  # [H, W, 3] uint8
    frame_times_s: np.ndarray  # [F] s
    tip_clearance_m: np.ndarray
    tracking_error_rad: np.ndarray
    contacts: dict = field(default_factory=dict)  # "robot geom / scene geom" -> number of targets in contact
    stop_reason: str = ""

    def summary(self) -> dict:
        """Plain-JSON summary (no image)."""
        clear = self.tip_clearance_m
        track = self.tracking_error_rad
        return {
            "stop_reason": self.stop_reason,
            "commands": int(clear.size),
            "reports": int(track.size),
            "min_tip_clearance_m": float(clear.min()) if clear.size else None,
            "max_tracking_error_deg": float(np.degrees(track.max())) if track.size else None,
            "contacts": dict(self.contacts),
            "frame_times_s": [float(t) for t in self.frame_times_s],
        }


def _latest_before(times: np.ndarray, t: float) -> int:
    """Index of the last entry of sorted `times` at or before t (0 if none)."""
    return max(int(np.searchsorted(times, t, side="right")) - 1, 0)


def replay_run(record: RunRecord, config: ReplayConfig | None = None) -> ReplayResult:
    """Replay a run log (see the module docstring) -> ReplayResult. Raises RunLogError when the log has no
    commanded targets and no plan, ConfigError for an unknown camera."""
    import mujoco

    from hairbot.assets import ENV_GEOMS
    from hairbot.head import default_head
    from hairbot.robot.model import default_robot

    config = config or ReplayConfig()
    config.validate()
    cmd_t, cmd_q = record.command_t, record.command_q
    if not len(cmd_q):
        if record.plan is None:
            raise RunLogError("replay: the log has no commanded targets and no plan: nothing to replay")
        cmd_q = np.asarray(record.plan["q"], dtype=np.float64)  # nothing was sent: show the plan
        cmd_t = np.asarray(record.plan["t"], dtype=np.float64)
    robot = default_robot()
    model = robot.model
    if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, config.camera) < 0:
        names = [model.camera(i).name for i in range(model.ncam)]
        raise ConfigError(f"replay: the scene has no camera {config.camera!r}; cameras: {names}")
    data = mujoco.MjData(model)
    head = default_head()
    T_head_world = np.linalg.inv(robot.T_world_head)
    env = {model.geom(name).id for name in ENV_GEOMS}

    clearance = np.empty(len(cmd_q))
    contacts: dict[str, int] = {}
    for k, q in enumerate(cmd_q):
        data.qpos[robot.qpos_adr] = q
        mujoco.mj_forward(model, data)
        tip_head = T_head_world[:3, :3] @ data.site_xpos[robot.tip_site] + T_head_world[:3, 3]
        clearance[k] = head.sdf(tip_head[None])[0]
        seen = set()
        for c in data.contact[: data.ncon]:
            pair = (c.geom1, c.geom2) if c.geom2 in env else (c.geom2, c.geom1)
            if pair[1] in env and pair[0] not in env:
                seen.add(f"{model.geom(pair[0]).name} / {model.geom(pair[1]).name}")
        for name in seen:
            contacts[name] = contacts.get(name, 0) + 1

    tracking = np.array(
        [float(np.abs(q - cmd_q[_latest_before(cmd_t, t)]).max()) for t, q in zip(record.state_t, record.state_q)]
    )
    times = np.linspace(cmd_t[0], cmd_t[-1], config.frames) if config.frames > 1 else cmd_t[-1:]
    strip = _render_strip(robot, data, record, cmd_t, cmd_q, times, config)
    return ReplayResult(strip, times, clearance, tracking, contacts, record.stop_reason)


def _render_strip(robot, data, record: RunRecord, cmd_t, cmd_q, times, config: ReplayConfig) -> np.ndarray:
    import cv2
    import mujoco

    model = robot.model
    renderer = mujoco.Renderer(model, config.height, config.width)
    rows = []
    try:
        for label, t_src, q_src in (("commanded", cmd_t, cmd_q), ("reported", record.state_t, record.state_q)):
            row = []
            for t in times:
                if len(q_src):
                    data.qpos[robot.qpos_adr] = q_src[_latest_before(t_src, t)]
                    mujoco.mj_forward(model, data)
                    renderer.update_scene(data, config.camera)
                    frame = np.ascontiguousarray(renderer.render())
                else:
                    frame = np.full((config.height, config.width, 3), 40, np.uint8)  # no reports logged
                cv2.putText(frame, f"{label} t={t:.2f} s", (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1)
                row.append(frame)
            rows.append(np.concatenate(row, axis=1))
    finally:
        renderer.close()
    body = np.concatenate(rows, axis=0)
    title = np.zeros((24, body.shape[1], 3), np.uint8)
    text = f"stop: {record.stop_reason}"
    limit = max(20, body.shape[1] // 7)
    cv2.putText(title, text[:limit], (6, 17), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1)
    return np.concatenate([title, body], axis=0)


def clearance_line(result: ReplayResult) -> str:
    """One line: commands, reports, closest tool tip to the head, worst tracking, contacts."""
    s = result.summary()
    clear = "n/a" if s["min_tip_clearance_m"] is None else f"{s['min_tip_clearance_m'] * 1000:.1f} mm"
    track = "n/a" if s["max_tracking_error_deg"] is None else f"{s['max_tracking_error_deg']:.2f} deg"
    pairs = ", ".join(f"{k} x{v}" for k, v in s["contacts"].items()) or "none"
    return (
        f"replay: {s['commands']} targets, {s['reports']} reports; tool tip to head min {clear}; "
        f"max tracking error {track}; contacts: {pairs}; stop: {s['stop_reason']}"
    )
