"""Generation of the synthetic combing dataset: the driver over the work units of one worker.

Paper, Experiments > "Data" and appendix "Data Processing": per training hairstyle about 1K random combing
motions rolled out in simulation, intermediate states and sub-motions recorded, low-quality samples filtered
(10K training transitions); 7 unseen styles give the test transitions; the states also serve the state-space
pre-training. Each state is voxelized as in the paper (dense oriented points -> 50K -> 64 x 64 x 128 grid).

The parts, one module each:
    hairbot.data.config    GenerateConfig, FilterConfig, preset_config: what determines a dataset's content
    hairbot.data.units     WorkUnit, work_units, plan_unit: the units and the layout of a unit's strokes in time
    hairbot.data.simulate  sample_unit, simulate_unit, finish_unit: one unit simulated, recorded and written
    hairbot.data.filters   FILTERS: the filter criteria of the candidate transitions
    hairbot.data.store     the on-disk layout (manifest, shards, report)
This module runs a worker's units (`generate_dataset`) and re-exports the names above.

Command line (`hairbot data generate`, see hairbot/commands/data.py):

    hairbot data generate --preset cpu-small --styles long_straight_middle,pixie --motions 20 --out DIR
    hairbot data generate --preset paper --styles train --motions 1000 --out DIR --device cuda:0

Scale-out: units are independent, so workers only need disjoint unit sets and a shared folder. A worker takes
every unit k (in manifest order) with k % n == i, for `--shard i/n`, or, without --shard, i = $RANK and
n = $WORLD_SIZE (set by torchrun; `--device cuda` then means cuda:$LOCAL_RANK). No process group is formed.

    # 8 GPUs of one machine
    torchrun --standalone --nproc-per-node 8 --no-python \
        hairbot data generate --preset paper --styles train --motions 1000 --out /data/combing --device cuda
    # 4 machines x 8 GPUs, a shared file system at /data (run on every machine, NODE = 0..3)
    torchrun --nnodes 4 --node-rank $NODE --nproc-per-node 8 --rdzv-backend c10d \
        --rdzv-endpoint $HEAD_NODE:29500 --no-python \
        hairbot data generate --preset paper --styles train --motions 1000 --out /data/combing --device cuda
    # any scheduler without torchrun (e.g. SLURM): one process per worker
    srun -n 32 bash -c 'hairbot data generate ... --shard $SLURM_PROCID/$SLURM_NTASKS --device cuda:$SLURM_LOCALID'

On a GPU the host's work runs alongside the solver, in threads: the recorded states are checked and voxelized
while the solver steps on, the next unit's strokes are sampled and the last unit written while a unit
simulates (`generate_dataset(pipelined=...)`; the shards are the same).

Rerunning the same command resumes: complete shards are skipped, interrupted ones redone from scratch. On the
CPU a resumed or split run is byte-identical to an uninterrupted one (tested; with gravity "always" each
process settles its styles again, to the same bits); on CUDA the solver's and the voxelizer's float atomics
make a redone unit equal only up to round-off.
"""

from __future__ import annotations

import sys
import time
import warnings
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path

from hairbot.data.config import FilterConfig, GenerateConfig, json_ready, preset_config
from hairbot.data.filters import FILTERS, moved_strands
from hairbot.data.simulate import (
    SimulatedUnit,
    UnitResult,
    code_version,
    finish_unit,
    generate_unit,
    robot_setup,
    sample_unit,
    settled_hair,
    simulate_unit,
    step_unit,
    unit_solver,
)
from hairbot.data.store import (
    FORMAT,
    MANIFEST,
    REPORT,
    VERSION,
    complete_shards,
    dataset_info,
    read_manifest,
    write_json,
)
from hairbot.data.units import UnitPlan, WorkUnit, last_recorded_steps, plan_unit, work_units
from hairbot.errors import ConfigError

__all__ = [
    "FILTERS",
    "FilterConfig",
    "GenerateConfig",
    "SimulatedUnit",
    "UnitPlan",
    "UnitResult",
    "WorkUnit",
    "code_version",
    "finish_unit",
    "generate_dataset",
    "generate_unit",
    "json_ready",
    "last_recorded_steps",
    "moved_strands",
    "plan_unit",
    "preset_config",
    "print_summary",
    "robot_setup",
    "sample_unit",
    "settled_hair",
    "simulate_unit",
    "step_unit",
    "unit_solver",
    "work_units",
]


def generate_dataset(
    config: GenerateConfig,
    root: str | Path,
    *,
    shard: tuple[int, int] = (0, 1),
    device: str = "cpu",
    progress: bool = True,
    pipelined: bool | None = None,
) -> dict:
    """Generate (or resume) this worker's units of a dataset under root; returns the run summary.

    shard (i, n): this worker does the units k with k % n == i. Complete shards are skipped. The manifest
    is written first (or checked against the config of the dataset already there); the report at the end.
    pipelined: sample the next unit and write the last one in threads while a unit simulates (None: on CUDA
    devices, where the host mostly waits on the GPU; on the CPU the solver needs the cores itself). The
    shards are the same either way.
    """
    from tqdm import tqdm

    config.validate()
    root = Path(root)
    i, n = shard
    if not (n >= 1 and 0 <= i < n):
        raise ConfigError(f"generate: expected shard (i, n) with 0 <= i < n, received {shard!r}")
    units = work_units(config)
    _write_or_check_manifest(root, config, units)
    mine = units[i::n]
    done = complete_shards(root)
    todo = [u for u in mine if u.name not in done]
    start = time.perf_counter()
    totals = {"units": 0, "candidates": 0, "transitions": 0}
    stages: dict[str, float] = {}
    bar = tqdm(
        total=sum(u.motions for u in todo) * config.spans_per_stroke,
        unit=" transitions",
        disable=not progress,
        desc=f"shard {i}/{n}",
        dynamic_ncols=True,
        smoothing=0.1,
    )

    def account(result: UnitResult) -> None:
        totals["units"] += 1
        totals["candidates"] += result.stats["candidates"]
        totals["transitions"] += result.stats["transitions"]
        for name, seconds in result.timings.items():
            stages[name] = stages.get(name, 0.0) + seconds
        bar.set_postfix(units=f"{totals['units']}/{len(todo)}", kept=totals["transitions"])

    if pipelined is None:
        pipelined = device.startswith("cuda")
    with bar:
        if pipelined:
            _pipelined(config, todo, root, device, bar.update, account)
        else:
            for unit in todo:
                account(generate_unit(config, unit, root, device=device, on_transitions=bar.update))
    wall = time.perf_counter() - start
    info = dataset_info(root)
    summary = {
        "shard": f"{i}/{n}",
        "device": device,
        "units_total": len(units),
        "units_assigned": len(mine),
        "units_skipped": len(mine) - len(todo),
        "units_done": totals["units"],
        "candidates": totals["candidates"],
        "transitions": totals["transitions"],
        "wall_s": wall,
        "candidates_per_hour": 3600.0 * totals["candidates"] / wall if wall > 0 else 0.0,
        "transitions_per_hour": 3600.0 * totals["transitions"] / wall if wall > 0 else 0.0,
        "stage_s": stages,
    }
    write_json(root / REPORT, {**info, "last_run": summary})
    return {**summary, "dataset": info}


def _pipelined(
    config: GenerateConfig,
    todo: list[WorkUnit],
    root: Path,
    device: str,
    on_transitions: Callable[[int], None],
    account: Callable[[UnitResult], None],
) -> None:
    """Generate units on a GPU with the host stages around the solver in threads: the next unit's strokes
    are sampled (robot checks), the unit's recorded states checked and voxelized, and the last unit
    filtered, written and committed while a unit simulates, when the host mostly waits on the GPU."""
    with ThreadPoolExecutor(1, "sample") as sampler, ThreadPoolExecutor(1, "write") as finisher:
        upcoming = sampler.submit(sample_unit, config, todo[0]) if todo else None
        finishing: Future | None = None
        for k, unit in enumerate(todo):
            sampled = upcoming
            upcoming = sampler.submit(sample_unit, config, todo[k + 1]) if k + 1 < len(todo) else None
            done = simulate_unit(
                config, unit, root, device=device, on_transitions=on_transitions, sampled=sampled, record_in_thread=True
            )
            if finishing is not None:
                account(finishing.result())
            finishing = finisher.submit(finish_unit, config, done, device)
        if finishing is not None:
            account(finishing.result())


def _write_or_check_manifest(root: Path, config: GenerateConfig, units: list[WorkUnit]) -> None:
    manifest = {
        "format": FORMAT,
        "version": VERSION,
        "config": config.to_dict(),
        "units": [u.name for u in units],
        "code_version": code_version(),
    }
    if not (root / MANIFEST).exists():
        write_json(root / MANIFEST, manifest)
        return
    old = read_manifest(root)
    before, now = _content(old["config"]), _content(manifest["config"])
    if before != now:
        diff = sorted(k for k in set(before) | set(now) if before.get(k) != now.get(k))
        raise ConfigError(
            f"{root}: holds a dataset generated with another configuration (differs in {diff}); "
            "resume with the same arguments or choose another --out"
        )
    if old.get("code_version") != manifest["code_version"]:
        warnings.warn(
            f"{root}: resuming with code {manifest['code_version']} on a dataset started with "
            f"{old.get('code_version')}",
            stacklevel=3,
        )


def _content(config: dict) -> dict:
    """A manifest's config as far as it decides the data: `settle_s_gravity` only counts with gravity "always",
    and a manifest written before the field existed settled nothing (0 s), so older datasets with scheduled
    gravity resume and older ones with gravity "always" do not mix with settled shards."""
    out = {"settle_s_gravity": 0.0, **config}
    if out.get("sim", {}).get("gravity_mode") != "always":
        del out["settle_s_gravity"]
    return out


def print_summary(summary: dict, stream=sys.stdout) -> None:
    """The end-of-run summary, human-readable."""
    d = summary["dataset"]
    print(
        f"shard {summary['shard']} on {summary['device']}: {summary['units_done']} units generated, "
        f"{summary['units_skipped']} already complete (of {summary['units_assigned']} assigned, "
        f"{summary['units_total']} in the dataset)",
        file=stream,
    )
    print(
        f"  {summary['transitions']} transitions kept of {summary['candidates']} candidates in "
        f"{summary['wall_s']:.1f} s: {summary['transitions_per_hour']:.0f} kept/h, "
        f"{summary['candidates_per_hour']:.0f} candidates/h",
        file=stream,
    )
    if summary["stage_s"]:
        print("  time: " + ", ".join(f"{k} {v:.1f} s" for k, v in summary["stage_s"].items()), file=stream)
    t = d["totals"]
    print(
        f"  dataset: {d['units']['complete']}/{d['units']['expected']} units, {t['transitions']} transitions, "
        f"{t['valid_states']} states; filtered {t['filtered']}; rejected strokes {t['rejected_strokes']}",
        file=stream,
    )
