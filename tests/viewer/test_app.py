"""The server without a browser: it starts on a free port, sends every frame with every layer on, refuses a
busy port; `hairbot view` answers bad input with one line."""

from __future__ import annotations

import socket
from pathlib import Path

import numpy as np
import pytest

from hairbot.cli import main
from hairbot.errors import ConfigError
from hairbot.viewer.app import Viewer, ViewerConfig, check_port_free
from hairbot.viewer.errors import PortInUse
from hairbot.viewer.layers import LayerToggles
from hairbot.viewer.source import open_source
from tests.viewer.helpers import write_episode, write_run_log, write_sim_run


@pytest.fixture
def busy_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen(1)
        yield s.getsockname()[1]


def test_check_port_free(busy_port):
    with pytest.raises(PortInUse, match=f"port {busy_port} on 127.0.0.1 is in use"):
        check_port_free("127.0.0.1", busy_port)
    check_port_free("127.0.0.1", 0)


def test_config_validation():
    with pytest.raises(ConfigError, match="color_by"):
        ViewerConfig(color_by="rainbow").validate()
    with pytest.raises(ConfigError, match="port"):
        ViewerConfig(port=70000).validate()


def test_viewer_sends_every_frame_with_every_layer(tmp_path: Path):
    source = open_source(write_episode(tmp_path / "episode", with_strands=True))
    config = ViewerConfig(port=0, toggles=LayerToggles(voxels=True, motion=True), keepout=True, cameras=True)
    viewer = Viewer(source, config).start()
    try:
        assert viewer.port > 0 and viewer.url().startswith("http://127.0.0.1:")
        for k in range(len(source)):
            viewer.show(k)
        assert set(viewer._nodes) >= {"/head/hair", "/beside/hair", "/head/voxels", "/head/motion", "/head/tool"}
        viewer.toggles.hair = False
        viewer.refresh()
        assert "/head/hair" not in viewer._nodes
    finally:
        viewer.close()


def test_viewer_moves_the_arm_along_a_log(tmp_path: Path):
    source = open_source(write_run_log(tmp_path / "run.jsonl", samples=3))
    viewer = Viewer(source, ViewerConfig(port=0)).start()
    try:
        moving = [k for k, m in enumerate(viewer.scene.meshes) if m.moves]
        viewer.show(0)
        before = np.array(viewer._mesh_handles[moving[-1]].position)
        viewer.show(2)
        after = np.array(viewer._mesh_handles[moving[-1]].position)
        assert np.linalg.norm(after - before) > 0.01
        assert "/track" in viewer._nodes
    finally:
        viewer.close()


def test_cli_errors_are_one_line(tmp_path: Path, capsys, busy_port):
    assert main(["view", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("hairbot view: error: ") and "not a path the viewer reads" in err and "\n" not in err
    run = write_sim_run(tmp_path / "sim")
    assert main(["view", str(run), "--port", str(busy_port)]) == 2
    err = capsys.readouterr().err.strip()
    assert (
        err
        == f"hairbot view: error: port {busy_port} on 127.0.0.1 is in use (another viewer?); pick another with --port"
    )
    assert main(["view", str(run), "--port", "70000"]) == 2
    assert "--port" in capsys.readouterr().err
    assert main(["view", str(run), "--host", "no.such.host.invalid"]) == 2
    assert "--host" in capsys.readouterr().err


def test_help_does_not_import_viser():
    import subprocess
    import sys

    code = "import sys; from hairbot.cli import build_parser; build_parser(); print('viser' in sys.modules)"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.stdout.strip() == "False", done.stderr


def test_cli_frame_out_of_range(tmp_path: Path, capsys):
    run = write_sim_run(tmp_path / "sim")
    assert main(["view", str(run), "--port", "0", "--frame", "5"]) == 2
    assert "--frame: expected 0 <= frame < 2" in capsys.readouterr().err


def test_playback_moves_the_slider_and_the_frame(tmp_path: Path):
    import threading
    import time

    source = open_source(write_episode(tmp_path / "episode", steps=2))
    viewer = Viewer(source, ViewerConfig(port=0, fps=20.0)).start()
    stop = threading.Event()
    thread = threading.Thread(target=viewer.serve, args=(stop, 0.01))
    try:
        viewer._gui["play"].value = True
        viewer.playback.playing = True  # the checkbox's callback does this for a browser's click
        thread.start()
        deadline = time.monotonic() + 5.0
        while viewer._gui["shown"] == 0 and time.monotonic() < deadline:
            stop.wait(0.02)
        assert viewer._gui["shown"] != 0 and viewer._gui["frame"].value == viewer._gui["shown"]
    finally:
        stop.set()
        thread.join(timeout=5)
        viewer.close()
