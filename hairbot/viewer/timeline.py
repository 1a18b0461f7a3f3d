"""Playback of a frame sequence: which frame to show as wall time passes, at `fps` frames per second, looping
or stopping at the end. No GUI here: the server (`hairbot.viewer.app`) ties it to a slider and a checkbox."""

from __future__ import annotations

from dataclasses import dataclass

from hairbot.errors import ConfigError


@dataclass
class Playback:
    """count frames; index the frame shown; playing whether time advances it; fps frames per second;
    loop: wrap to frame 0 after the last (else stop there)."""

    count: int
    index: int = 0
    playing: bool = False
    fps: float = 2.0
    loop: bool = True
    _carry_s: float = 0.0

    def __post_init__(self) -> None:
        if self.count < 1:
            raise ConfigError(f"Playback.count: expected >= 1 frame, got {self.count}")
        self.seek(self.index)

    def seek(self, index: int) -> int:
        """Show frame `index` (clipped to the sequence); the time toward the next frame restarts."""
        self.index = min(max(int(index), 0), self.count - 1)
        self._carry_s = 0.0
        return self.index

    def advance(self, elapsed_s: float) -> bool:
        """Let `elapsed_s` of wall time pass; True when the frame shown changed."""
        if not self.playing or self.count == 1 or self.fps <= 0:
            return False
        self._carry_s += max(float(elapsed_s), 0.0)
        steps = int(self._carry_s * self.fps)
        if steps == 0:
            return False
        self._carry_s -= steps / self.fps
        before = self.index
        if self.loop:
            self.index = (self.index + steps) % self.count
        else:
            self.index = min(self.index + steps, self.count - 1)
            if self.index == self.count - 1:
                self.playing = False
        return self.index != before
