"""The synthetic combing dataset (paper, Experiments > "Data"): stroke sampling checked by the robot stack,
batched generation with filtering, sharded resumable zarr storage, and torch loaders."""

from __future__ import annotations

from hairbot._lazy import lazy_exports

_WHERE = {
    "StateDataset": ".dataset",
    "PretrainStates": ".pretraining",
    "PretrainStatesConfig": ".pretraining",
    "TransitionDataset": ".dataset",
    "make_loader": ".dataset",
    "FILTERS": ".filters",
    "FilterConfig": ".config",
    "GenerateConfig": ".config",
    "WorkUnit": ".units",
    "generate_dataset": ".generate",
    "generate_unit": ".simulate",
    "preset_config": ".config",
    "work_units": ".units",
    "DatasetError": ".store",
    "Shard": ".store",
    "dataset_info": ".store",
    "read_manifest": ".store",
    "SampledStroke": ".strokes",
    "StrokeRejected": ".strokes",
    "StrokeSampler": ".strokes",
    "StrokeSamplerConfig": ".strokes",
    "StrokeSamplingError": ".strokes",
    "check_stroke": ".strokes",
}

__all__ = list(_WHERE)
__getattr__, __dir__ = lazy_exports(__name__, _WHERE, globals())
