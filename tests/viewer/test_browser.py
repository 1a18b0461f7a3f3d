"""End to end: `hairbot view` on a sim folder, opened in headless Chromium; the screenshot shows the hair.

Skipped where Chromium is absent (`.ci/run` installs it from the system's packages)."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

from tests.viewer.browser import HeadlessChromium, find_chromium
from tests.viewer.helpers import write_sim_run

CHROMIUM = find_chromium()
MIN_HAIR_PIXELS = 2500
"""Pixels in the hair's colour range the screenshot must hold (the 60 test strands cover about 10,000)."""
PANEL_TIMEOUT_S = 60.0
"""Longest wait for the viewer's panel to arrive over the websocket (the first load compiles shaders)."""
DRAW_TIMEOUT_S = 60.0
"""Longest wait, after that, for the hair to be drawn (SwiftShader on a loaded machine is slow)."""
HIDE_NOTIFICATIONS = (
    "document.head.insertAdjacentHTML('beforeend', "
    "'<style>.mantine-Notifications-root { display: none !important; }</style>')"
)
"""The 'software WebGL' notice has an orange bar in the hair's colour range: hidden before counting."""


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for_page(url: str, server: subprocess.Popen, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if server.poll() is not None:
            raise AssertionError(f"hairbot view exited with {server.returncode}: {server.stderr.read()}")
        try:
            urllib.request.urlopen(url, timeout=2).read(64)
            return
        except OSError:
            time.sleep(0.3)
    raise AssertionError(f"{url} did not answer within {timeout_s:.0f} s")


@pytest.mark.skipif(CHROMIUM is None, reason="no chromium on PATH (apt-get install chromium); browser test skipped")
def test_view_sim_run_in_headless_chromium(tmp_path: Path):
    from hairbot.viewer.colors import is_hair_color

    run = write_sim_run(tmp_path / "sim")
    port = free_port()
    url = f"http://127.0.0.1:{port}/"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    server = subprocess.Popen(
        [sys.executable, "-m", "hairbot.cli", "view", str(run), "--port", str(port)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        wait_for_page(url, server)
        with HeadlessChromium(CHROMIUM, window=(800, 600)) as browser:
            browser.open(url)
            deadline, text = time.monotonic() + PANEL_TIMEOUT_S, ""
            while "Layers" not in text and time.monotonic() < deadline:  # the GUI has arrived over the websocket
                time.sleep(0.5)
                text = browser.evaluate("document.body.innerText") or ""
            assert "Layers" in text and "initial" in text, f"the viewer's panel did not load: {text[:300]!r}"
            browser.evaluate(HIDE_NOTIFICATIONS)
            hair, deadline = 0, time.monotonic() + DRAW_TIMEOUT_S
            while time.monotonic() < deadline:  # software WebGL takes a few frames to draw everything
                image = browser.screenshot()
                hair = int(is_hair_color(image).sum())
                if hair >= MIN_HAIR_PIXELS:
                    break
                time.sleep(1.0)
        import cv2

        cv2.imwrite(str(tmp_path / "viewer.png"), image[..., ::-1])
        background = (image.astype(int).min(axis=-1) >= 250).mean()
        assert background < 0.9, f"the page is nearly blank ({background:.0%} white): {tmp_path / 'viewer.png'}"
        assert hair >= MIN_HAIR_PIXELS, f"{hair} hair-coloured pixels < {MIN_HAIR_PIXELS}: {tmp_path / 'viewer.png'}"
    finally:
        server.send_signal(signal.SIGTERM)
        try:
            server.wait(timeout=20)
        except subprocess.TimeoutExpired:
            server.kill()
            server.wait(timeout=10)
    assert server.returncode == 0, server.stderr.read()
