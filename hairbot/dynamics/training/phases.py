"""The training phases `hairbot train` runs, by name: each builds its `Task` (lazily, after the loop seeds)
and its datasets from a dataset folder.

    toy        ToyTask on synthetic volumes (no dataset folder): the plumbing check
    pretrain   Phase 1, state latent space pre-training: the 3D VQ-VAE-2 reconstructs `StateDataset` states
    dynamics   Phase 2, dynamics learning: the ControlNet motion path edits the frozen pre-trained latents,
               on `TransitionDataset` transitions

A real phase plugs in by returning `PhaseSetup(make_task, train_set, eval_set)` where `make_task()` builds the
model (pre-trained parts loaded and `requires_grad_(False)`) and a `loss(batch)` with a "total" key. Until the
models land in `hairbot.dynamics`, pretrain and dynamics check their data and then refuse, naming what is missing.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import NoReturn

from torch.utils.data import Dataset

from hairbot.dynamics.training.config import TrainConfig
from hairbot.dynamics.training.errors import TrainingError
from hairbot.dynamics.training.task import Task


@dataclass(frozen=True)
class PhaseSetup:
    """What the loop needs from a phase."""

    make_task: Callable[[], Task]
    """Builds the task (the model is initialised inside it, after the loop has seeded every generator)."""
    train_set: Dataset
    """Training samples."""
    eval_set: Dataset | None = None
    """Held-out samples for the eval interval (None: no evaluation)."""


def toy_phase(data: Path | None, config: TrainConfig) -> PhaseSetup:
    """ToyTask on 64 synthetic volumes, 16 held out; `data` is not used."""
    from hairbot.dynamics.training.toy import ToyDataset, ToyTask

    return PhaseSetup(make_task=ToyTask, train_set=ToyDataset(64, seed=1234), eval_set=ToyDataset(16, seed=4321))


def pretrain_phase(data: Path | None, config: TrainConfig) -> PhaseSetup:
    """Phase 1 on the dataset's states (training styles; the unseen ones held out)."""
    from hairbot.data.dataset import StateDataset

    StateDataset(_need_data(data, "pretrain"), split="train")  # the folder is checked before the refusal
    _refuse("pretrain", "the 3D VQ-VAE-2 state autoencoder", "hairbot.dynamics.autoencoder")


def dynamics_phase(data: Path | None, config: TrainConfig) -> PhaseSetup:
    """Phase 2 on the dataset's transitions (training styles; the unseen ones held out)."""
    from hairbot.data.dataset import TransitionDataset

    TransitionDataset(_need_data(data, "dynamics"), split="train", motion_map=False)
    _refuse("dynamics", "the ControlNet motion path over a pre-trained autoencoder", "hairbot.dynamics.controlnet")


PHASES = {"toy": toy_phase, "pretrain": pretrain_phase, "dynamics": dynamics_phase}
"""Phase name -> function (data folder or None, TrainConfig) -> PhaseSetup."""


def make_phase(name: str, data: Path | None, config: TrainConfig) -> PhaseSetup:
    """The named phase's setup; TrainingError for an unknown name (listing the valid ones)."""
    if name not in PHASES:
        raise TrainingError(f"unknown training phase {name!r}; valid: {', '.join(PHASES)}")
    return PHASES[name](data, config)


def _need_data(data: Path | None, phase: str) -> Path:
    if data is None:
        raise TrainingError(f"phase {phase!r}: needs a dataset folder (--data DIR, from `hairbot data generate`)")
    return Path(data)


def _refuse(phase: str, what: str, module: str) -> NoReturn:
    """Refuse the phase in one line: the model module is not there yet, or there but not wired in here."""
    if importlib.util.find_spec(module) is None:
        raise TrainingError(f"phase {phase!r}: needs {what} ({module}), which is not built yet")
    raise TrainingError(f"phase {phase!r}: {module} exists but is not wired into hairbot.dynamics.training.phases yet")
