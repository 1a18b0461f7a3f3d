"""The viewer's server: a viser page with the MuJoCo scene, a source's frames on a timeline, and toggles for
each layer (`hairbot.viewer.layers`), the keep-out zones and the arm's tool path.

Scene graph (world frame, z up, m): /scene/<geom> the scene's visual meshes (the arm's move with each frame's
arm configuration), /floor, /track (the comb tip's world path of an arm track), /head (the head frame: hair,
voxels, motion map, stroke, comb, keep-out zones, camera frusta as children), /beside (a copy of the head
frame shifted by `ViewerConfig.beside_offset_m`, holding the second hair).
"""

from __future__ import annotations

import errno
import socket
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from hairbot.errors import require
from hairbot.viewer.colors import linear_rgb
from hairbot.viewer.errors import PortInUse, ViewerError
from hairbot.viewer.hair import COLOR_MODES
from hairbot.viewer.keepout import eye_spheres, keepout_edges
from hairbot.viewer.layers import LayerBuilder, LayerToggles
from hairbot.viewer.payloads import Points, Segments
from hairbot.viewer.scene_geometry import SceneGeometry
from hairbot.viewer.source import Source
from hairbot.viewer.timeline import Playback
from hairbot.viewer.tool import tip_path

MIN_FPS, MAX_FPS = 0.5, 30.0
"""Range of the playback speed, frames/s."""
TRACK_START = (120, 60, 220)
"""World tool path of an arm track, at its start (violet)."""
TRACK_END = (40, 200, 255)
"""... and at its end (light blue)."""


@dataclass(kw_only=True)
class ViewerConfig:
    """How the viewer serves and what it shows first."""

    host: str = "127.0.0.1"
    """Interface to listen on (127.0.0.1: this machine only; reach it from a laptop through an SSH forward)."""
    port: int = 8080
    """TCP port of the page and its websocket."""
    color_by: str = "depth"
    """Initial hair colouring: depth | displacement."""
    hair_width_px: float = 2.5
    """Hair line width on screen, px."""
    beside_offset_m: tuple[float, float, float] = (0.0, 0.42, 0.0)
    """World offset of the second hair from the first, m (+y: to the side, clear of the arm)."""
    camera_head: tuple[float, float, float] = (0.42, 0.36, 0.16)
    """Initial camera position in the head frame, m (front right, above: the demo stroke's side)."""
    fps: float = 2.0
    """Playback speed, frames/s."""
    start_frame: int = 0
    """Frame shown first (clipped to the source's frames)."""
    toggles: LayerToggles = field(default_factory=LayerToggles)
    """Layers on at the start."""
    keepout: bool = False
    """Keep-out zones on at the start."""
    cameras: bool = False
    """Perception camera frusta on at the start."""

    def validate(self) -> "ViewerConfig":
        require(self, 0 <= self.port <= 65535, "port", "0..65535 (0: any free port)")
        require(self, self.color_by in COLOR_MODES, "color_by", f"one of {list(COLOR_MODES)}")
        require(self, self.hair_width_px > 0, "hair_width_px", "> 0 px")
        require(self, MIN_FPS <= self.fps <= MAX_FPS, "fps", f"{MIN_FPS}..{MAX_FPS} frames/s")
        require(self, self.start_frame >= 0, "start_frame", ">= 0")
        return self


def check_port_free(host: str, port: int) -> None:
    """PortInUse if `port` on `host` cannot be bound now (viser itself would quietly take the next one);
    ViewerError if the host is not an address of this machine."""
    if port == 0:
        return
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except socket.gaierror as exc:
        raise ViewerError(f"--host {host!r}: not a host name or address ({exc.strerror})") from None
    family, _, _, _, address = infos[0]
    with socket.socket(family, socket.SOCK_STREAM) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind(address)
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                raise PortInUse(host, port) from None
            raise ViewerError(f"cannot listen on {host}:{port} ({exc.strerror or exc})") from None


def _wxyz(R: np.ndarray) -> np.ndarray:
    import mujoco

    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=np.float64).reshape(9))
    return q


class Viewer:
    """Serves `source` (see the module docstring). `start()` opens the server; `show(i)` shows frame i;
    `serve(stop)` plays back until the event is set; `close()` stops the server."""

    def __init__(self, source: Source, config: ViewerConfig | None = None):
        self.source = source
        self.config = (config or ViewerConfig()).validate()
        self.toggles = LayerToggles(**vars(self.config.toggles))
        self.toggles.color_by = self.config.color_by
        self.scene = SceneGeometry(source.scene_path)
        self.builder = LayerBuilder()
        self.playback = Playback(len(source), fps=self.config.fps)
        self.server = None
        self._lock = threading.RLock()
        self._mesh_handles: dict[int, object] = {}
        self._nodes: dict[str, object] = {}
        self._gui: dict[str, object] = {}

    # ------------------------------------------------------------------------------------------ server
    def start(self) -> "Viewer":
        import viser

        cfg = self.config
        check_port_free(cfg.host, cfg.port)
        self.server = viser.ViserServer(host=cfg.host, port=cfg.port, verbose=False)
        if cfg.port and self.server.get_port() != cfg.port:  # taken between the check and the bind
            self.server.stop()
            raise PortInUse(cfg.host, cfg.port)
        self.server.gui.configure_theme(control_width="large")
        self._add_scene()
        self._add_gui()
        first = self.playback.seek(self.config.start_frame)
        self.show(first)
        self._gui["frame"].value = first
        return self

    @property
    def port(self) -> int:
        """The port served on."""
        return self.server.get_port()

    def url(self) -> str:
        """http://host:port of the page."""
        return f"http://{self.config.host}:{self.port}"

    def close(self) -> None:
        """Stop the server."""
        if self.server is not None:
            self.server.stop()
            self.server = None

    def serve(self, stop: threading.Event, tick_s: float = 0.05) -> None:
        """Play back (when playing) until `stop` is set."""
        last = time.monotonic()
        while not stop.wait(tick_s):
            now = time.monotonic()
            with self._lock:
                if self.playback.advance(now - last):
                    self.show(self.playback.index)
                    self._gui["frame"].value = self.playback.index  # after show: the slider's callback skips it
                if not self.playback.playing and self._gui.get("play") is not None and self._gui["play"].value:
                    self._gui["play"].value = False
            last = now

    # ------------------------------------------------------------------------------------------- scene
    def _add_scene(self) -> None:
        scene = self.server.scene
        scene.set_up_direction("+z")
        positions, wxyz = self.scene.poses()
        for k, mesh in enumerate(self.scene.meshes):
            self._mesh_handles[k] = scene.add_mesh_simple(
                f"/scene/{mesh.name}",
                mesh.vertices,
                mesh.faces,
                color=mesh.color,
                opacity=None if mesh.opacity >= 1.0 else mesh.opacity,
                side="double",
                position=positions[k],
                wxyz=wxyz[k],
            )
        if self.scene.floor_z is not None:
            scene.add_grid("/floor", width=3.0, height=3.0, position=(0.0, 0.0, self.scene.floor_z))
        T = self.scene.T_world_head()
        head_wxyz = _wxyz(T[:3, :3])
        scene.add_frame("/head", show_axes=False, position=T[:3, 3], wxyz=head_wxyz)
        beside = T[:3, 3] + np.asarray(self.config.beside_offset_m)
        scene.add_frame("/beside", show_axes=False, position=beside, wxyz=head_wxyz)
        self._add_keepout()
        self._frusta = self._send("/head/cameras", self._camera_frusta(), width_px=1.5, visible=self.config.cameras)
        if self.source.arm_track is not None:
            tips = self.scene.tip_path_world(self.source.arm_track)
            self.scene.set_arm(self.scene_home())  # back where the meshes were sent
            self._send("/track", tip_path(tips, TRACK_START, TRACK_END), width_px=3.0)
        camera = T[:3, :3] @ np.asarray(self.config.camera_head) + T[:3, 3]
        self.server.initial_camera.position = tuple(camera)
        self.server.initial_camera.look_at = tuple(T[:3, 3] + T[:3, :3] @ np.array([0.0, 0.0, 0.02]))
        self.server.initial_camera.up = (0.0, 0.0, 1.0)

    def _add_keepout(self) -> None:
        scene, visible = self.server.scene, self.config.keepout
        self._keepout = [self._send("/head/keepout/edges", keepout_edges(), width_px=1.5, visible=visible)]
        for sphere in eye_spheres():
            self._keepout.append(
                scene.add_icosphere(
                    f"/head/keepout/{sphere.name}",
                    radius=sphere.radius_m,
                    color=sphere.color,
                    opacity=sphere.opacity,
                    position=tuple(sphere.center),
                    visible=visible,
                )
            )

    def _camera_frusta(self) -> Segments:
        """The source's perception views, or the default capture's viewpoints."""
        from hairbot.perception.cameras import Intrinsics
        from hairbot.viewer.frusta import capture_frusta, frustum_segments

        if self.source.camera_poses is not None:
            return frustum_segments(self.source.camera_poses, self.source.camera_intrinsics or Intrinsics.d405())
        return capture_frusta()

    def _send(self, name: str, payload: Segments | Points | None, width_px: float = 2.0, visible: bool = True):
        """Put a payload under `name` (replacing what was there); None removes the node."""
        scene = self.server.scene
        old = self._nodes.pop(name, None)
        if payload is None or len(payload) == 0:
            if old is not None:
                old.remove()
            return None
        if isinstance(payload, Segments):
            colors = linear_rgb(payload.colors)
            handle = scene.add_line_segments(
                name, payload.points, colors, thickness=width_px, thickness_units="screen", visible=visible
            )
        else:
            handle = scene.add_point_cloud(
                name, payload.points, payload.colors, point_size=payload.size_m, precision="float32", visible=visible
            )
        self._nodes[name] = handle
        return handle

    # --------------------------------------------------------------------------------------------- gui
    def _add_gui(self) -> None:
        gui, count = self.server.gui, len(self.source)
        gui.add_markdown(f"**{self.source.title}**  \n_{self.source.kind}: {self.source.path}_")
        with gui.add_folder("Timeline"):
            frame = gui.add_slider("frame", 0, max(count - 1, 1), 1, 0, disabled=count == 1)
            play = gui.add_checkbox("play", False, disabled=count == 1)
            fps = gui.add_slider("frames/s", MIN_FPS, MAX_FPS, 0.5, self.config.fps)
            self._gui.update(frame=frame, play=play, label=gui.add_markdown(""), text=gui.add_markdown(""))
            if self.source.curve is not None:
                self._add_curve(*self.source.curve)

        @frame.on_update
        def _(_) -> None:
            with self._lock:
                if self._gui.get("shown") != int(frame.value):
                    self.playback.seek(int(frame.value))
                    self.show(self.playback.index)

        @play.on_update
        def _(_) -> None:
            with self._lock:
                self.playback.playing = bool(play.value)

        @fps.on_update
        def _(_) -> None:
            self.playback.fps = float(fps.value)

        with gui.add_folder("Layers"):
            color = gui.add_dropdown("hair colour", list(COLOR_MODES), initial_value=self.toggles.color_by)
            boxes = {
                "hair": "hair",
                "beside": "hair beside (predicted / before)",
                "voxels": "voxel state (orientation)",
                "motion": "motion map",
                "tool_path": "tool path and comb",
            }
            checks = {k: gui.add_checkbox(text, getattr(self.toggles, k)) for k, text in boxes.items()}
            keepout = gui.add_checkbox("keep-out zones", self.config.keepout)
            cameras = gui.add_checkbox(self._cameras_label(), self.config.cameras)
            scene = gui.add_checkbox("scene (arm, head, table)", True)

        @color.on_update
        def _(_) -> None:
            self.toggles.color_by = str(color.value)
            self.refresh()

        for key, box in checks.items():

            def toggle(_, key=key, box=box) -> None:
                setattr(self.toggles, key, bool(box.value))
                self.refresh()

            box.on_update(toggle)

        @keepout.on_update
        def _(_) -> None:
            for handle in self._keepout:
                if handle is not None:
                    handle.visible = bool(keepout.value)

        @cameras.on_update
        def _(_) -> None:
            if self._frusta is not None:
                self._frusta.visible = bool(cameras.value)

        @scene.on_update
        def _(_) -> None:
            for handle in self._mesh_handles.values():
                handle.visible = bool(scene.value)

    def _cameras_label(self) -> str:
        if self.source.camera_poses is not None:
            return f"cameras ({len(self.source.camera_poses)} perception views)"
        return "cameras (default capture views)"

    def _add_curve(self, what: str, values: np.ndarray) -> None:
        from viser import uplot

        x = np.flatnonzero(np.isfinite(values)).astype(np.float64)
        if len(x) == 0:
            return
        self.server.gui.add_uplot(
            (x, np.asarray(values, dtype=np.float64)[x.astype(int)]),
            (uplot.Series(label="frame"), uplot.Series(label=what, stroke="#1f6feb", width=2)),
            title=f"{what} by frame",
            aspect=1.6,
        )

    # -------------------------------------------------------------------------------------------- show
    def refresh(self) -> None:
        """Resend the frame shown (after a toggle changed)."""
        self.show(self.playback.index)

    def show(self, index: int) -> None:
        """Send frame `index`'s layers, arm pose and text."""
        with self._lock:
            frame = self.source.frame(index)
            layers = self.builder.layers(index, frame, self.toggles)
            width = self.config.hair_width_px
            self._send("/head/hair", layers["hair"], width_px=width)
            self._send("/beside/hair", layers["beside"], width_px=width)
            self._send("/head/voxels", layers["voxels"])
            self._send("/head/motion", layers["motion"])
            self._send("/head/tool_path", layers["tool_path"], width_px=3.0)
            self._send("/head/tool", layers["tool"], width_px=5.0)
            self._send("/head/other_paths", layers["other_paths"], width_px=3.0)
            label = self._nodes.pop("/beside/label", None)
            if label is not None:
                label.remove()
            if layers["beside"] is not None and frame.beside_label:
                self._nodes["/beside/label"] = self.server.scene.add_label(
                    "/beside/label", frame.beside_label, position=(0.0, 0.0, 0.2), anchor="bottom-center"
                )
            self._pose_arm(frame.arm_q)
            self._gui["label"].content = f"**{index} / {len(self.source) - 1}**: {frame.label}"
            self._gui["text"].content = frame.text
            self._gui["shown"] = index

    def _pose_arm(self, q: np.ndarray | None) -> None:
        key = None if q is None else tuple(np.round(np.asarray(q, float), 6))
        if self._gui.get("arm") == key:
            return
        self.scene.set_arm(q if q is not None else self.scene_home())
        positions, wxyz = self.scene.poses()
        for k, mesh in enumerate(self.scene.meshes):
            if mesh.moves:
                self._mesh_handles[k].position = positions[k]
                self._mesh_handles[k].wxyz = wxyz[k]
        self._gui["arm"] = key

    def scene_home(self) -> np.ndarray | None:
        """The arm's home configuration [6] rad (the scene's keyframe), or None without an arm."""
        import mujoco

        m = self.scene.model
        if self.scene.arm_qpos_adr is None or m.nkey == 0:
            return None
        key = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "home")
        return m.key_qpos[max(key, 0)][self.scene.arm_qpos_adr].copy()


def serve(source: Source, config: ViewerConfig | None = None, stop: threading.Event | None = None) -> None:
    """Start a viewer of `source`, print its URL (stdout), play back until `stop` is set (or Ctrl-C), stop."""
    viewer = Viewer(source, config).start()
    print(f"hairbot view: serving {source.kind} {source.path} at {viewer.url()}  (Ctrl-C to stop)", flush=True)
    stop = stop or threading.Event()
    try:
        viewer.serve(stop)
    except KeyboardInterrupt:
        pass
    finally:
        viewer.close()
