"""The training phases `hairbot train` runs, by name: each builds its `Task` (lazily, after the loop seeds)
and its datasets from a dataset folder.

    toy        ToyTask on synthetic volumes (no dataset folder): the plumbing check
    pretrain   Phase 1, state latent space pre-training: `PretrainTask` on `StateDataset` states
    dynamics   Phase 2, dynamics learning: `DynamicsTask` on `TransitionDataset` transitions, starting from the
               pretrain run folder `TrainConfig.pretrained` (ControlNet, V-FiLM and V-1layer presets)
    v-unet     The V-UNet baseline end to end: `VUNetTask` on transitions (no pre-training)
    pc-gnn     The PC-GNN baseline end to end: `PointGNNTask` on transitions (no pre-training, no motion maps)

Every hair phase builds `TrainConfig.model` (a `hairbot.dynamics.presets` preset of the phase's architecture)
and trains on the dataset's training styles, holding out its unseen styles (if it has any) for the eval
interval. The dataset must be on the model's grid. A new phase plugs in by returning
`PhaseSetup(make_task, train_set, eval_set)`.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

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
    """Phase 1 on the dataset's states."""
    from hairbot.data import dataset
    from hairbot.dynamics.training.hair_tasks import PretrainTask

    model = _model(config, "pretrain", "latent-editing")
    root = _need_data(data, "pretrain")
    train_set = _on_grid(dataset.StateDataset(root, split="train"), model, config.model, root)
    eval_set = _held_out(lambda: dataset.StateDataset(root, split="unseen"))
    return PhaseSetup(make_task=functools.partial(PretrainTask, model), train_set=train_set, eval_set=eval_set)


def dynamics_phase(data: Path | None, config: TrainConfig) -> PhaseSetup:
    """Phase 2 on the dataset's transitions, from the pre-trained autoencoder of `config.pretrained`."""
    from hairbot.data import dataset
    from hairbot.dynamics.training.hair_tasks import DynamicsTask, pretrained_autoencoder

    model = _model(config, "dynamics", "latent-editing")
    root = _need_data(data, "dynamics")
    if config.pretrained is None:
        raise TrainingError(
            "phase 'dynamics': TrainConfig.pretrained: expected the folder of a pretrain run "
            '(--config \'{"preset": "dynamics-cpu", "pretrained": "RUN_DIR"}\'), got None'
        )
    weights = pretrained_autoencoder(config.pretrained, model)
    motion = model.motion
    train_set = _on_grid(dataset.TransitionDataset(root, split="train", motion=motion), model, config.model, root)
    eval_set = _held_out(lambda: dataset.TransitionDataset(root, split="unseen", motion=motion))
    return PhaseSetup(functools.partial(DynamicsTask, model, weights), train_set=train_set, eval_set=eval_set)


def vunet_phase(data: Path | None, config: TrainConfig) -> PhaseSetup:
    """The V-UNet baseline on the dataset's transitions, from scratch."""
    from hairbot.data import dataset
    from hairbot.dynamics.training.baseline_tasks import VUNetTask

    model = _model(config, "v-unet", "v-unet")
    root = _need_data(data, "v-unet")
    motion = model.motion
    train_set = _on_grid(dataset.TransitionDataset(root, split="train", motion=motion), model, config.model, root)
    eval_set = _held_out(lambda: dataset.TransitionDataset(root, split="unseen", motion=motion))
    return PhaseSetup(functools.partial(VUNetTask, model), train_set=train_set, eval_set=eval_set)


def pcgnn_phase(data: Path | None, config: TrainConfig) -> PhaseSetup:
    """The PC-GNN baseline on the dataset's transitions (points and key poses; no motion maps), from scratch."""
    from hairbot.data import dataset
    from hairbot.dynamics.training.baseline_tasks import PointGNNTask

    model = _model(config, "pc-gnn", "pc-gnn")
    root = _need_data(data, "pc-gnn")

    def transitions(split: str):
        return dataset.TransitionDataset(root, split=split, motion=model.motion, motion_map=False)

    train_set = _on_grid(transitions("train"), model, config.model, root)
    eval_set = _held_out(lambda: transitions("unseen"))
    return PhaseSetup(functools.partial(PointGNNTask, model), train_set=train_set, eval_set=eval_set)


PHASES = {
    "toy": toy_phase,
    "pretrain": pretrain_phase,
    "dynamics": dynamics_phase,
    "v-unet": vunet_phase,
    "pc-gnn": pcgnn_phase,
}
"""Phase name -> function (data folder or None, TrainConfig) -> PhaseSetup."""


def make_phase(name: str, data: Path | None, config: TrainConfig) -> PhaseSetup:
    """The named phase's setup; TrainingError for an unknown name (listing the valid ones)."""
    if name not in PHASES:
        raise TrainingError(f"unknown training phase {name!r}; valid: {', '.join(PHASES)}")
    return PHASES[name](data, config)


TRAINED_BY = {"latent-editing": "pretrain, then dynamics", "v-unet": "v-unet", "pc-gnn": "pc-gnn"}
"""Architecture -> the phases that train it (for the error of a preset given to the wrong phase)."""


def _model(config: TrainConfig, phase: str, architecture: str):
    """`config.model`'s preset, checked to be of `architecture`; TrainingError naming the right phase if not."""
    from hairbot.dynamics.presets import architecture_of, model_preset

    model = model_preset(config.model)
    found = architecture_of(model)
    if found != architecture:
        raise TrainingError(
            f"phase {phase!r}: TrainConfig.model {config.model!r} is a {found} model; phase {phase!r} trains "
            f"{architecture} presets (train {config.model!r} with `hairbot train {TRAINED_BY[found]}`)"
        )
    return model


def _need_data(data: Path | None, phase: str) -> Path:
    if data is None:
        raise TrainingError(f"phase {phase!r}: needs a dataset folder (--data DIR, from `hairbot data generate`)")
    return Path(data)


def _on_grid(data: Dataset, model, preset: str, root: Path) -> Dataset:
    """`data` itself, after checking that its grid is the model's and that it has samples."""
    grid = data.shards.grid
    if grid != model.grid:
        raise TrainingError(
            f"{root}: states on a {'x'.join(map(str, grid.shape))} grid of {grid.voxel_m:.4g} m voxels, but model "
            f"preset {preset!r} reads {'x'.join(map(str, model.grid.shape))} at {model.grid.voxel_m:.4g} m; "
            "generate the data on the model's grid or choose the model preset of the data's grid"
        )
    if len(data) == 0:
        raise TrainingError(f"{root}: no training samples (training styles) in this dataset")
    return data


def _held_out(make: Callable[[], Dataset]) -> Dataset | None:
    """The unseen styles' samples, or None when the dataset has none."""
    data = make()
    return data if len(data) else None
