"""Playback: frames advance with wall time at fps, loop or stop at the end."""

from __future__ import annotations

import pytest

from hairbot.errors import ConfigError
from hairbot.viewer.timeline import Playback


def test_advances_at_fps_and_loops():
    p = Playback(3, fps=2.0, playing=True)
    assert not p.advance(0.4) and p.index == 0
    assert p.advance(0.2) and p.index == 1  # 0.6 s at 2 frames/s: one frame, 0.1 s carried
    assert p.advance(1.0) and p.index == 0  # two more: 2 -> wraps to 0
    p.seek(10)
    assert p.index == 2


def test_stops_at_the_end_without_loop_and_not_when_paused():
    p = Playback(3, fps=10.0, playing=True, loop=False)
    p.advance(5.0)
    assert p.index == 2 and not p.playing
    paused = Playback(3)
    assert not paused.advance(10.0) and paused.index == 0


def test_needs_a_frame():
    with pytest.raises(ConfigError, match="count"):
        Playback(0)
