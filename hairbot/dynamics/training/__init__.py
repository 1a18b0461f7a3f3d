"""Training of the learned dynamics (paper: "State Latent Space Pre-training" and "Dynamics Learning"): one
loop for every phase, generic over a small `Task` (a model, a collate, a loss), with gradient accumulation,
bf16 autocast on CUDA, data parallelism through torchrun, a CSV log with a loss-curve PNG, and checkpoints
(safetensors + JSON, no pickle) that resume bit-exactly.

    from hairbot.dynamics.training import ToyDataset, ToyTask, TrainConfig, train
    summary = train(ToyTask, ToyDataset(64), TrainConfig(steps=20, global_batch=8, micro_batch=4), "out/toy")
"""

from __future__ import annotations

from hairbot._lazy import lazy_exports

_WHERE = {
    "TrainConfig": ".config",
    "PRESETS": ".config",
    "load_config": ".config",
    "Task": ".task",
    "BatchStream": ".task",
    "ToyTask": ".toy",
    "ToyDataset": ".toy",
    "PretrainTask": ".hair_tasks",
    "DynamicsTask": ".hair_tasks",
    "VUNetTask": ".baseline_tasks",
    "PointGNNTask": ".baseline_tasks",
    "train": ".loop",
    "Checkpoint": ".checkpoint",
    "load_checkpoint": ".checkpoint",
    "latest_checkpoint": ".checkpoint",
    "PHASES": ".phases",
    "PhaseSetup": ".phases",
    "make_phase": ".phases",
    "Distributed": ".distributed",
    "setup_distributed": ".distributed",
    "draw_loss_curves": ".plot",
    "TrainingError": ".errors",
    "CheckpointError": ".errors",
}

__all__ = list(_WHERE)
__getattr__, __dir__ = lazy_exports(__name__, _WHERE, globals())
