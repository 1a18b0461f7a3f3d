"""The training loop, nanoGPT's `train.py` as functions: set up (processes, seeds, model, optimiser), resume,
then per optimiser step: accumulate gradients over micro-batches (bf16 autocast on CUDA), average them over
ranks, clip, step the optimiser and the schedule; log, evaluate and checkpoint at their intervals.

Data parallel: every rank holds the whole model (rank 0's initial weights are broadcast) and its share of each
global batch (`BatchStream`); after a step's accumulation the gradients and the step's losses are averaged
over ranks in one flat all-reduce, and floating buffers (EMA codebooks, ...) follow rank 0's, what
`DistributedDataParallel` does with `no_sync()` during accumulation. Doing it here rather than wrapping the
model lets a `Task.loss` call any part of its model, and leaves frozen or unused parameters out of the way.
Rank 0 alone writes logs, the progress bar and checkpoints.
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections.abc import Callable
from contextlib import nullcontext
from dataclasses import dataclass, field
from pathlib import Path

import torch
import torch.distributed as dist
from torch.utils.data import Dataset
from tqdm import tqdm

from hairbot.dynamics.training.checkpoint import (
    latest_checkpoint,
    load_checkpoint,
    restore_training_state,
    save_checkpoint,
)
from hairbot.dynamics.training.config import TrainConfig
from hairbot.dynamics.training.distributed import Distributed, gather_state, setup_distributed
from hairbot.dynamics.training.errors import CheckpointError, TrainingError
from hairbot.dynamics.training.log import RunLog
from hairbot.dynamics.training.optim import make_optimizer, make_scheduler, trainable_parameters
from hairbot.dynamics.training.rng import capture_rng, restore_rng, seed_everything
from hairbot.dynamics.training.task import BatchStream, Task, to_device
from hairbot.errors import ConfigError
from hairbot.files import atomic_write


@dataclass
class Run:
    """Everything a running phase holds."""

    config: TrainConfig
    ctx: Distributed
    task: Task
    optimizer: torch.optim.Optimizer
    scheduler: torch.optim.lr_scheduler.LambdaLR
    stream: BatchStream
    run_dir: Path
    step: int = 0
    """Optimiser steps done."""
    start_step: int = 0
    """The step this process started (or resumed) at."""
    window: dict[str, float] = field(default_factory=dict)
    """Sums of the step losses since the last log row (checkpointed: a resumed run logs the same rows)."""
    window_steps: int = 0
    """Steps summed in `window`."""


def train(
    make_task: Callable[[], Task],
    train_set: Dataset,
    config: TrainConfig,
    run_dir: str | Path,
    *,
    eval_set: Dataset | None = None,
    resume: bool = False,
    progress: bool = True,
    on_step: Callable[[int], None] | None = None,
) -> dict:
    """Train `make_task()`'s model on `train_set` up to `config.steps` optimiser steps, writing log.csv,
    loss.png, config.json and checkpoints into `run_dir` (and, for a task with `export(folder)`, its model into
    `run_dir/model` at the end); `resume` continues from its newest checkpoint.
    `on_step(step)` is called after each step (tests stop a run with it). Returns the run's summary."""
    config = config.validate()
    run = setup(make_task, train_set, config, Path(run_dir), resume)
    log = RunLog(run.run_dir, resume_step=run.start_step if resume else None)
    bar = tqdm(
        total=config.steps, initial=run.step, file=sys.stderr, disable=not (progress and run.ctx.is_main), unit="step"
    )
    batches = run.stream.from_step(run.step)
    window_start = started = time.perf_counter()
    timed_steps = 0  # steps of this process since the last log row (samples/s)
    last: dict[str, float] = {}
    evaluated: dict[str, float] = {}
    last_eval: dict[str, float] = {}
    checkpoint = latest_checkpoint(run.run_dir) if run.ctx.is_main else None
    while run.step < config.steps:
        last = train_step(run, next(batches))
        run.step += 1
        run.window_steps += 1
        timed_steps += 1
        for k, v in last.items():
            run.window[k] = run.window.get(k, 0.0) + v
        bar.update(1)
        bar.set_postfix(loss=f"{last['total']:.4g}", refresh=False)
        if config.eval_interval and eval_set is not None and run.step % config.eval_interval == 0:
            evaluated = last_eval = evaluate(run, eval_set)
        if run.step % config.log_interval == 0 or run.step == config.steps:
            elapsed = time.perf_counter() - window_start
            row = {"step": run.step, **{k: v / run.window_steps for k, v in run.window.items()}}
            row.update({f"eval_{k}": v for k, v in evaluated.items()} if evaluated else {})
            row["samples_per_s"] = timed_steps * config.global_batch / max(elapsed, 1e-9)
            row["elapsed_s"] = time.perf_counter() - started
            if run.ctx.is_main:
                log.append(row)
            run.window, run.window_steps, timed_steps, evaluated = {}, 0, 0, {}
            window_start = time.perf_counter()
        if run.step % config.checkpoint_interval == 0 or run.step == config.steps:
            checkpoint = write_checkpoint(run) or checkpoint
        if on_step is not None:
            on_step(run.step)
    bar.close()
    exported = export(run)
    total = time.perf_counter() - started
    done = run.step - run.start_step
    return {
        "task": run.task.name,
        "run_dir": str(run.run_dir),
        "start_step": run.start_step,
        "step": run.step,
        "world_size": run.ctx.world_size,
        "device": str(run.ctx.device),
        "losses": last,
        "eval": last_eval,
        "samples_per_s": done * config.global_batch / total if done else 0.0,
        "elapsed_s": total,
        "checkpoint": str(checkpoint) if checkpoint else None,
        "log": str(log.csv_path),
        "plot": str(log.png_path),
        "model": str(exported) if exported else None,
    }


def export(run: Run) -> Path | None:
    """Rank 0: the task's `export(folder)`, if it has one, into RUN_DIR/model (a usable model file set)."""
    save = getattr(run.task, "export", None)
    if save is None or not run.ctx.is_main:
        return None
    return save(run.run_dir / "model")


def setup(make_task: Callable[[], Task], train_set: Dataset, config: TrainConfig, run_dir: Path, resume: bool) -> Run:
    """Join the processes, seed, build the task, optimiser, schedule and batch stream; resume or start fresh."""
    ctx = setup_distributed(config.device)
    accumulation = config.accumulation(ctx.world_size)  # raises if the global batch does not split
    found = check_run_dir(run_dir, config, resume)
    seed_everything(config.seed)  # the model's initial weights: the same on every rank and every world size
    task = make_task()
    task.model.to(ctx.device)
    broadcast_module(task.model, ctx, buffers_only=False)
    optimizer = make_optimizer(task.model, config)
    scheduler = make_scheduler(optimizer, config)
    stream = BatchStream(
        train_set,
        task.collate,
        global_batch=config.global_batch,
        micro_batch=config.micro_batch,
        seed=config.seed,
        rank=ctx.rank,
        world_size=ctx.world_size,
        num_workers=config.num_workers,
    )
    if stream.per_rank // config.micro_batch != accumulation:
        raise TrainingError(f"accumulation: expected {accumulation}, got {stream.per_rank // config.micro_batch}")
    run = Run(config, ctx, task, optimizer, scheduler, stream, run_dir)
    if resume:
        resume_from(run, load_checkpoint(found), len(train_set))
    else:
        seed_everything(config.seed + ctx.rank)  # dropout and other draws differ between ranks
        if ctx.is_main:
            text = config.to_json().encode()
            atomic_write(run_dir / "config.json", lambda f: f.write(text))
    return run


def check_run_dir(run_dir: Path, config: TrainConfig, resume: bool, task: str | None = None) -> Path | None:
    """The newest checkpoint of `run_dir` (its JSON file), checked against the request before any work:
    `resume` needs one, written by `task` (if given) with the same config but for `RESUMABLE_FIELDS`; a fresh
    run needs none. Raises CheckpointError saying which."""
    found = latest_checkpoint(run_dir)
    if resume and found is None:
        raise CheckpointError(f"{run_dir}: --resume, but it holds no complete checkpoint")
    if not resume and found is not None:
        raise CheckpointError(f"{run_dir}: holds checkpoints already ({found.name}); resume it or choose a new folder")
    if found is None:
        return None
    try:
        meta = json.loads(found.read_text())
        saved = TrainConfig.from_dict(meta["config"])
    except (OSError, KeyError, json.JSONDecodeError, ConfigError) as exc:
        raise CheckpointError(f"{found}: unreadable checkpoint config ({type(exc).__name__}: {exc})") from None
    if task is not None and meta.get("task") != task:
        raise CheckpointError(f"{found}: written by task {meta.get('task')!r}, not {task!r}")
    changed = saved.differences(config)
    if changed:
        detail = ", ".join(f"{k} {a!r} -> {b!r}" for k, (a, b) in sorted(changed.items()))
        raise CheckpointError(f"{found}: written with another config ({detail}); use a new folder")
    return found


def resume_from(run: Run, checkpoint, dataset_size: int) -> None:
    """Load every state from `checkpoint` (checked by `check_run_dir`) after checking its task and data."""
    meta = checkpoint.meta
    if meta.get("task") != run.task.name:
        raise CheckpointError(f"{checkpoint.path}: written by task {meta.get('task')!r}, not {run.task.name!r}")
    if meta["data"]["dataset_size"] != dataset_size:
        raise CheckpointError(
            f"{checkpoint.path}: trained on {meta['data']['dataset_size']} samples, this dataset has {dataset_size}"
        )
    restore_training_state(checkpoint, run.task.model, run.optimizer, run.scheduler)
    run.step = run.start_step = checkpoint.step
    run.window = dict(meta["log_window"]["sums"])
    run.window_steps = int(meta["log_window"]["steps"])
    rng = checkpoint.rng_state(run.ctx.rank)
    if rng is None or meta["world_size"] != run.ctx.world_size:  # another world size: same data, other draws
        seed_everything(run.config.seed + run.ctx.rank + 7919 * run.step)
    else:
        restore_rng(*rng)


def train_step(run: Run, micro_batches: list[dict]) -> dict[str, float]:
    """One optimiser step over this rank's micro-batches; returns the step's losses averaged over ranks."""
    model, optimizer, config, device = run.task.model, run.optimizer, run.config, run.ctx.device
    model.train()
    optimizer.zero_grad(set_to_none=True)
    autocast = (
        torch.autocast(device_type="cuda", dtype=torch.bfloat16)
        if config.bf16 and device.type == "cuda"
        else nullcontext()
    )
    sums: dict[str, torch.Tensor] = {}
    for batch in micro_batches:
        with autocast:
            losses = run.task.loss(to_device(batch, device))
        if "total" not in losses:
            raise TrainingError(f"{run.task.name}: loss() returned {sorted(losses)}; expected a 'total' key")
        (losses["total"] / len(micro_batches)).backward()
        for k, v in losses.items():
            sums[k] = sums.get(k, 0.0) + v.detach().float() / len(micro_batches)
    step_losses = average_gradients(model, sums, run.ctx)
    if not math.isfinite(step_losses["total"]):
        raise TrainingError(f"{run.task.name}: non-finite loss at step {run.step + 1}: {step_losses}")
    params = [p for _, p in trainable_parameters(model)]
    norm = torch.nn.utils.clip_grad_norm_(params, config.grad_clip if config.grad_clip > 0 else math.inf)
    step_losses["lr"] = optimizer.param_groups[0]["lr"]
    step_losses["grad_norm"] = float(norm)
    optimizer.step()
    run.scheduler.step()
    broadcast_module(model, run.ctx, buffers_only=True)
    return step_losses


def average_gradients(model: torch.nn.Module, losses: dict[str, torch.Tensor], ctx: Distributed) -> dict[str, float]:
    """Average the trainable parameters' gradients and the step's `losses` over ranks in one all-reduce
    (a parameter without a gradient counts as zero); returns the losses as floats."""
    keys = sorted(losses, key=lambda k: k != "total")  # "total" first, then the task's order
    values = torch.stack([losses[k].to(ctx.device) for k in keys])
    if ctx.active:
        params = [p for _, p in trainable_parameters(model)]
        grads = [p.grad if p.grad is not None else torch.zeros_like(p) for p in params]
        flat = torch.cat([g.reshape(-1).float() for g in grads] + [values.float()])
        dist.all_reduce(flat, op=dist.ReduceOp.SUM)
        flat /= ctx.world_size
        offset = 0
        for p in params:
            n = p.numel()
            p.grad = flat[offset : offset + n].view_as(p).to(p.dtype).clone()
            offset += n
        values = flat[offset:]
    return {k: float(v) for k, v in zip(keys, values.tolist())}


def broadcast_module(model: torch.nn.Module, ctx: Distributed, buffers_only: bool) -> None:
    """Rank 0's floating buffers (and parameters, unless `buffers_only`) copied to every rank."""
    if not ctx.active:
        return
    tensors = [b for b in model.buffers() if b.is_floating_point()]
    if not buffers_only:
        tensors = list(model.parameters()) + tensors
    with torch.no_grad():
        for t in tensors:
            dist.broadcast(t.data, src=0)


@torch.no_grad()
def evaluate(run: Run, eval_set: Dataset) -> dict[str, float]:
    """Mean losses over the first eval_batches x micro_batch held-out samples (fixed order, each rank its
    share, every sample weighted alike: the same for any world size); the generators are left as they were."""
    config, ctx, task = run.config, run.ctx, run.task
    rng = capture_rng()
    task.model.eval()
    count = min(len(eval_set), config.eval_batches * config.micro_batch)
    mine = list(range(ctx.rank, count, ctx.world_size))
    sums: dict[str, float] = {}
    autocast = (
        torch.autocast(device_type="cuda", dtype=torch.bfloat16)
        if config.bf16 and ctx.device.type == "cuda"
        else nullcontext()
    )
    for start in range(0, len(mine), config.micro_batch):
        chunk = mine[start : start + config.micro_batch]
        batch = to_device(task.collate([eval_set[i] for i in chunk]), ctx.device)
        with autocast:
            losses = task.loss(batch)
        for k, v in losses.items():
            sums[k] = sums.get(k, 0.0) + float(v) * len(chunk)
    keys = sorted(sums, key=lambda k: k != "total")
    totals = torch.tensor([sums[k] for k in keys] + [float(len(mine))], dtype=torch.float64, device=ctx.device)
    if ctx.active:
        dist.all_reduce(totals, op=dist.ReduceOp.SUM)
    restore_rng(*rng)
    n = float(totals[-1]) or 1.0
    return {k: float(v) / n for k, v in zip(keys, totals[:-1].tolist())}


def write_checkpoint(run: Run) -> Path | None:
    """Every rank's generator states to rank 0, which writes the checkpoint; returns its path there."""
    rng = gather_state(*capture_rng(), run.ctx)
    if not run.ctx.is_main:
        return None
    epoch, in_epoch = run.stream.position(run.step)
    meta = {
        "task": run.task.name,
        "config": run.config.to_dict(),
        "world_size": run.ctx.world_size,
        "data": {
            "epoch": epoch,
            "step_in_epoch": in_epoch,
            "steps_per_epoch": run.stream.steps_per_epoch,
            "dataset_size": len(run.stream.dataset),
            "samples_seen": run.step * run.config.global_batch,
        },
        "log_window": {"sums": run.window, "steps": run.window_steps},
    }
    return save_checkpoint(
        run.run_dir,
        step=run.step,
        model=run.task.model,
        optimizer=run.optimizer,
        scheduler=run.scheduler,
        rng=rng,
        meta=meta,
        keep=run.config.keep_checkpoints,
    )
