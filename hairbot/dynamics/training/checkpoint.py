"""Checkpoints that resume a run exactly, without pickle: tensors in safetensors, everything else in JSON.

`RUN_DIR/checkpoints/step-00000100.safetensors` holds, by flat key:
    model.<state_dict key>                  the model's parameters and buffers
    optimizer.state.<param id>.<name>       AdamW's per-parameter tensors (exp_avg, exp_avg_sq, step)
    rng.<rank>.torch_cpu | .torch_cuda_<i>  torch generator states, uint8
    rng.<rank>.numpy_keys                   numpy's MT19937 keys, uint32
    rng.<rank>.python_state                 Python's `random` state, int64
`RUN_DIR/checkpoints/step-00000100.json` holds the rest: format, step, task, config, world size, the data
position (epoch, step in epoch, samples per epoch, dataset size), the optimiser's param groups and non-tensor
state, the scheduler's state dict, the RNG scalars of each rank, the run's running counters, and the tensor
file's name and size. Both are written atomically, the tensors first: a JSON file whose tensor file is there
with the size it names is a complete checkpoint, so a run killed while writing leaves the previous one usable.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

import torch
from safetensors.torch import load as load_tensors
from safetensors.torch import save as save_tensors

from hairbot.dynamics.training.errors import CheckpointError
from hairbot.files import atomic_write

FORMAT = "hairbot-train-checkpoint/1"
"""The `format` of a checkpoint's JSON file."""
CHECKPOINT_DIR = "checkpoints"
"""Folder of a run directory holding its checkpoints."""
_NAME = re.compile(r"^step-(\d{8})\.json$")


@dataclass(frozen=True, eq=False)
class Checkpoint:
    """A loaded checkpoint: `meta` (the JSON file) and `tensors` (flat keys, CPU)."""

    path: Path
    meta: dict
    tensors: dict[str, torch.Tensor]

    @property
    def step(self) -> int:
        return int(self.meta["step"])

    def model_state(self) -> dict[str, torch.Tensor]:
        return _section(self.tensors, "model.")

    def rng_state(self, rank: int) -> tuple[dict[str, torch.Tensor], dict] | None:
        """(tensors, scalars) of `rank`'s generators, or None if the run had fewer ranks."""
        scalars = self.meta["rng"].get(str(rank))
        return None if scalars is None else (_section(self.tensors, f"rng.{rank}."), scalars)


def checkpoint_paths(run_dir: Path, step: int) -> tuple[Path, Path]:
    """(tensors, JSON) file paths of step `step` in `run_dir`."""
    folder = Path(run_dir) / CHECKPOINT_DIR
    return folder / f"step-{step:08d}.safetensors", folder / f"step-{step:08d}.json"


def complete_checkpoints(run_dir: Path) -> list[Path]:
    """JSON files of the complete checkpoints of `run_dir`, oldest first."""
    folder = Path(run_dir) / CHECKPOINT_DIR
    if not folder.is_dir():
        return []
    found = []
    for path in folder.iterdir():
        match = _NAME.match(path.name)
        if not match:
            continue
        tensors = path.with_suffix(".safetensors")
        try:
            size = json.loads(path.read_text()).get("tensors_bytes")
        except (OSError, json.JSONDecodeError, AttributeError):
            continue
        if tensors.is_file() and tensors.stat().st_size == size:
            found.append((int(match.group(1)), path))
    return [p for _, p in sorted(found)]


def latest_checkpoint(run_dir: Path) -> Path | None:
    """The JSON file of the newest complete checkpoint of `run_dir`, or None."""
    paths = complete_checkpoints(run_dir)
    return paths[-1] if paths else None


def save_checkpoint(
    run_dir: Path,
    *,
    step: int,
    model: torch.nn.Module,
    optimizer: torch.optim.Optimizer,
    scheduler: torch.optim.lr_scheduler.LRScheduler,
    rng: list[tuple[dict[str, torch.Tensor], dict]],
    meta: dict,
    keep: int,
) -> Path:
    """Write step `step`'s checkpoint (`rng`: every rank's `capture_rng()`, rank order; `meta`: the run's own
    JSON fields) and remove all but the newest `keep`. Returns the JSON file's path."""
    tensors = {f"model.{k}": _cpu(v) for k, v in model.state_dict().items()}
    optim_tensors, optim_meta = flatten_optimizer(optimizer.state_dict())
    tensors.update(optim_tensors)
    rng_meta = {}
    for rank, (rank_tensors, scalars) in enumerate(rng):
        tensors.update({f"rng.{rank}.{k}": _cpu(v) for k, v in rank_tensors.items()})
        rng_meta[str(rank)] = scalars
    tensor_path, json_path = checkpoint_paths(run_dir, step)
    data = save_tensors(tensors, metadata={"format": FORMAT, "step": str(step)})
    atomic_write(tensor_path, lambda f: f.write(data))
    scheduler_state = {k: v for k, v in scheduler.state_dict().items()}
    document = {
        "format": FORMAT,
        "step": step,
        **meta,
        "optimizer": optim_meta,
        "scheduler": scheduler_state,
        "rng": rng_meta,
        "tensors_file": tensor_path.name,
        "tensors_bytes": len(data),
    }
    text = json.dumps(document, indent=1).encode()
    atomic_write(json_path, lambda f: f.write(text))
    for old in complete_checkpoints(run_dir)[:-keep]:
        old.unlink(missing_ok=True)
        old.with_suffix(".safetensors").unlink(missing_ok=True)
    return json_path


def load_checkpoint(path: Path) -> Checkpoint:
    """Read a checkpoint (its JSON file, or the run directory: its newest). Raises CheckpointError."""
    path = Path(path)
    if path.is_dir():
        found = latest_checkpoint(path)
        if found is None:
            raise CheckpointError(f"{path}: no complete checkpoint in {path / CHECKPOINT_DIR}")
        path = found
    try:
        meta = json.loads(path.read_text())
        data = path.with_name(meta["tensors_file"]).read_bytes()
        tensors = load_tensors(data)
    except (OSError, KeyError, TypeError, json.JSONDecodeError) as exc:
        raise CheckpointError(f"{path}: unreadable checkpoint ({type(exc).__name__}: {exc})") from None
    except Exception as exc:  # safetensors raises its own error types for corrupt files
        raise CheckpointError(f"{path}: unreadable tensors ({type(exc).__name__}: {exc})") from None
    if meta.get("format") != FORMAT:
        raise CheckpointError(f"{path}: expected format {FORMAT!r}, got {meta.get('format')!r}")
    return Checkpoint(path=path, meta=meta, tensors=tensors)


def restore_training_state(
    checkpoint: Checkpoint,
    model: torch.nn.Module,
    optimizer: torch.optim.Optimizer,
    scheduler: torch.optim.lr_scheduler.LRScheduler,
) -> None:
    """Load the model, optimiser and scheduler states of `checkpoint` into them (the RNG is restored apart)."""
    try:
        model.load_state_dict(checkpoint.model_state(), strict=True)
    except RuntimeError as exc:
        detail = " ".join(str(exc).split())
        raise CheckpointError(f"{checkpoint.path}: does not fit the model ({detail[:300]})") from None
    device = next(iter(model.parameters())).device
    state = unflatten_optimizer(checkpoint.tensors, checkpoint.meta["optimizer"], optimizer.state_dict(), device)
    try:
        optimizer.load_state_dict(state)
    except (ValueError, KeyError) as exc:
        raise CheckpointError(f"{checkpoint.path}: optimiser state does not fit ({exc})") from None
    scheduler.load_state_dict(checkpoint.meta["scheduler"])


def flatten_optimizer(state_dict: dict) -> tuple[dict[str, torch.Tensor], dict]:
    """An optimiser state dict -> (tensors `optimizer.state.<id>.<name>`, JSON: param groups + the rest)."""
    tensors, scalars = {}, {}
    for pid, entry in state_dict["state"].items():
        for name, value in entry.items():
            if torch.is_tensor(value):
                tensors[f"optimizer.state.{pid}.{name}"] = _cpu(value)
            else:
                scalars.setdefault(str(pid), {})[name] = value
    groups = [{k: list(v) if isinstance(v, tuple) else v for k, v in g.items()} for g in state_dict["param_groups"]]
    return tensors, {"param_groups": groups, "state_scalars": scalars}


def unflatten_optimizer(tensors: dict[str, torch.Tensor], meta: dict, current: dict, device: torch.device) -> dict:
    """Inverse of `flatten_optimizer`; `current` (the live optimiser's state dict) gives which group values
    are tuples. Tensors go to `device` (the optimiser's `load_state_dict` casts them to the parameters)."""
    state: dict[int, dict] = {}
    for key, value in _section(tensors, "optimizer.state.").items():
        pid, name = key.split(".", 1)
        state.setdefault(int(pid), {})[name] = value.to(device) if name != "step" else value
    for pid, entry in meta["state_scalars"].items():
        state.setdefault(int(pid), {}).update(entry)
    groups = []
    for saved, live in zip(meta["param_groups"], current["param_groups"]):
        groups.append({k: tuple(v) if isinstance(live.get(k), tuple) else v for k, v in saved.items()})
    if len(meta["param_groups"]) != len(current["param_groups"]):
        raise CheckpointError(
            f"optimiser: expected {len(current['param_groups'])} parameter groups, got {len(meta['param_groups'])}"
        )
    return {"state": state, "param_groups": groups}


def _section(tensors: dict[str, torch.Tensor], prefix: str) -> dict[str, torch.Tensor]:
    return {k[len(prefix) :]: v for k, v in tensors.items() if k.startswith(prefix)}


def _cpu(value: torch.Tensor) -> torch.Tensor:
    """A CPU copy, contiguous and sharing memory with nothing (safetensors refuses shared storage)."""
    return value.detach().to("cpu", copy=True).contiguous()
