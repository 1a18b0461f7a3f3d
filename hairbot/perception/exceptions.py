"""The errors of the perception layer: one root, `PerceptionError`; `ViewError` names the view that failed."""

from __future__ import annotations

from hairbot.errors import HairbotError


class PerceptionError(HairbotError):
    """Hair state estimation failed (too few usable views, no point seen by two of them, ...)."""


class ViewError(PerceptionError, ValueError):
    """One input view is unusable: no hair in its mask, no valid depth, intrinsics that do not match its image,
    a pose that is not a rigid transform. The message starts with the view's name."""

    def __init__(self, view: str, problem: str):
        self.view = view
        self.problem = problem
        super().__init__(f"view {view!r}: {problem}")
