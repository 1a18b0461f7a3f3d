"""The errors of training: one root under `HairbotError`, and what failed."""

from __future__ import annotations

from hairbot.errors import HairbotError


class TrainingError(HairbotError):
    """A training run cannot start or go on (a phase whose model is missing, a non-finite loss, ...)."""


class CheckpointError(TrainingError):
    """A checkpoint is missing, incomplete, unreadable, or belongs to another config, model or dataset."""
