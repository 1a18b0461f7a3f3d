"""`TrainConfig`: one typed config for every training phase (optimiser, schedule, batching, intervals, device),
its JSON form and the named presets.

Batching: `global_batch` samples make one optimiser step, over all ranks; each rank runs forward/backward on
`micro_batch` samples at a time and accumulates `global_batch / (micro_batch * world_size)` of them
(`accumulation(world_size)`), so a run's optimisation does not depend on how many processes share it.
Learning rate: linear warm-up from 0 to `lr` over `warmup_steps`, then a cosine down to `min_lr` at
`decay_steps` (default: `steps`, fixed when the run starts) and `min_lr` after it.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from hairbot.dynamics.presets import PRESETS as MODEL_PRESETS
from hairbot.errors import ConfigError, require
from hairbot.files import read_json_object

RESUMABLE_FIELDS = frozenset(
    {"steps", "device", "num_workers", "log_interval", "checkpoint_interval", "eval_interval", "eval_batches"}
)
"""Fields a resumed run may change: they say how long and where to run, not what is optimised."""


@dataclass(kw_only=True, frozen=True)
class TrainConfig:
    """How to optimise one training phase (see the module docstring for batching and the schedule)."""

    steps: int = 1000
    """Optimiser steps to run in total (a resumed run continues up to this)."""
    global_batch: int = 32
    """Samples per optimiser step, summed over all ranks."""
    micro_batch: int = 8
    """Samples per forward/backward pass on one rank; global_batch / (micro_batch * ranks) passes accumulate."""
    lr: float = 3e-4
    """Peak learning rate, reached at the end of the warm-up."""
    min_lr: float = 3e-5
    """Learning rate at the end of the cosine decay and after it."""
    warmup_steps: int = 100
    """Steps of linear warm-up from 0 to lr."""
    decay_steps: int | None = None
    """Step at which the cosine reaches min_lr; None: steps (of the run's first start)."""
    weight_decay: float = 0.0
    """AdamW decoupled weight decay, applied to weights of 2 or more dimensions only (not biases, norms)."""
    betas: tuple[float, float] = (0.9, 0.95)
    """AdamW moment coefficients."""
    grad_clip: float = 1.0
    """Clip the global gradient norm to this; 0: no clipping."""
    seed: int = 0
    """Seed of the model initialisation, the data order (per epoch) and every random generator."""
    log_interval: int = 10
    """Steps between rows of log.csv and redraws of loss.png."""
    checkpoint_interval: int = 100
    """Steps between checkpoints (one is also written at the last step)."""
    keep_checkpoints: int = 2
    """Newest checkpoints kept on disk; older ones are removed."""
    eval_interval: int = 0
    """Steps between evaluations on the held-out set (a multiple of log_interval); 0: none."""
    eval_batches: int = 4
    """Micro-batches of held-out samples per evaluation, over all ranks."""
    bf16: bool = True
    """bfloat16 autocast of forward passes on CUDA; the CPU always runs float32."""
    device: str = "cpu"
    """torch device: cpu, cuda (= cuda:$LOCAL_RANK under torchrun) or cuda:N."""
    num_workers: int = 0
    """DataLoader worker processes per rank."""
    model: str = "cpu-small"
    """Dynamics model preset the hair phases build (`hairbot.dynamics.presets.PRESETS`; pretrain and dynamics:
    latent-editing presets, v-unet and pc-gnn: their own)."""
    pretrained: str | None = None
    """Dynamics phase: the pretrain run folder whose newest checkpoint gives the frozen autoencoder."""

    def __post_init__(self) -> None:
        if isinstance(self.betas, list):
            object.__setattr__(self, "betas", tuple(self.betas))

    def validate(self) -> TrainConfig:
        """Raise ConfigError("TrainConfig.<field>: expected ..., got ...") at the first bad field."""
        for name in ("steps", "global_batch", "micro_batch", "log_interval", "checkpoint_interval", "keep_checkpoints"):
            require(self, _is_int(getattr(self, name)) and getattr(self, name) >= 1, name, "an integer >= 1")
        for name in ("warmup_steps", "eval_interval", "eval_batches", "num_workers", "seed"):
            require(self, _is_int(getattr(self, name)) and getattr(self, name) >= 0, name, "an integer >= 0")
        require(
            self,
            self.global_batch % self.micro_batch == 0,
            "global_batch",
            f"a multiple of micro_batch {self.micro_batch}",
        )
        require(self, _is_number(self.lr) and self.lr > 0, "lr", "a number > 0")
        require(
            self, _is_number(self.min_lr) and 0 <= self.min_lr <= self.lr, "min_lr", f"a number in [0, lr={self.lr}]"
        )
        require(
            self, self.decay_steps is None or (_is_int(self.decay_steps) and self.decay_steps >= 1), "decay_steps",
            "None or an integer >= 1",
        )  # fmt: skip
        require(self, _is_number(self.weight_decay) and self.weight_decay >= 0, "weight_decay", "a number >= 0")
        require(
            self,
            isinstance(self.betas, tuple)
            and len(self.betas) == 2
            and all(_is_number(b) and 0 <= b < 1 for b in self.betas),
            "betas",
            "two numbers in [0, 1)",
        )
        require(self, _is_number(self.grad_clip) and self.grad_clip >= 0, "grad_clip", "a number >= 0 (0: off)")
        require(
            self,
            self.eval_interval % self.log_interval == 0 if _is_int(self.eval_interval) else False,
            "eval_interval",
            f"0 or a multiple of log_interval {self.log_interval}",
        )
        require(self, isinstance(self.bf16, bool), "bf16", "true or false")
        require(self, _is_device(self.device), "device", "'cpu', 'cuda' or 'cuda:N'")
        require(self, self.model in MODEL_PRESETS, "model", f"a dynamics model preset ({', '.join(MODEL_PRESETS)})")
        require(self, self.pretrained is None or isinstance(self.pretrained, str), "pretrained", "None or a folder")
        return self

    def accumulation(self, world_size: int = 1) -> int:
        """Micro-batches each rank accumulates per optimiser step; ConfigError if the global batch does not split."""
        per_step = self.micro_batch * world_size
        if self.global_batch % per_step:
            raise ConfigError(
                f"TrainConfig.global_batch: expected a multiple of micro_batch x ranks = {self.micro_batch} x "
                f"{world_size} = {per_step}, got {self.global_batch}"
            )
        return self.global_batch // per_step

    def replace(self, **changes) -> TrainConfig:
        """A validated copy with some fields changed."""
        return dataclasses.replace(self, **changes).validate()

    def to_dict(self) -> dict:
        """JSON-ready dict of every field (tuples become lists)."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self).items()}

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2)

    @classmethod
    def from_dict(cls, data: Mapping) -> TrainConfig:
        """Inverse of `to_dict` (missing fields take their defaults); unknown keys raise ConfigError in one line."""
        if not isinstance(data, Mapping):
            raise ConfigError(f"TrainConfig: expected a JSON object of fields, got {type(data).__name__}")
        names = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(data) - set(names))
        if unknown:
            raise ConfigError(f"TrainConfig: unknown fields {unknown}; valid: {names}")
        return cls(**dict(data)).validate()

    @classmethod
    def from_json(cls, text: str) -> TrainConfig:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ConfigError(f"TrainConfig: not valid JSON ({exc})") from None
        return cls.from_dict(data)

    def differences(self, other: TrainConfig, ignore: frozenset[str] = RESUMABLE_FIELDS) -> dict[str, tuple]:
        """{field: (self's value, other's value)} where the two differ, leaving out `ignore`."""
        a, b = self.to_dict(), other.to_dict()
        return {k: (a[k], b[k]) for k in a if k not in ignore and a[k] != b[k]}


def toy_config() -> TrainConfig:
    """The toy phase's preset: a few CPU seconds (the tests' and the command's plumbing check)."""
    return TrainConfig(
        steps=20, global_batch=8, micro_batch=4, lr=1e-2, min_lr=1e-3, warmup_steps=2, log_interval=5,
        checkpoint_interval=10, eval_interval=10, eval_batches=2,
    )  # fmt: skip


def pretrain_cpu_config() -> TrainConfig:
    """State autoencoder pre-training at CPU size (proves the code path)."""
    return TrainConfig(steps=200, global_batch=4, micro_batch=2, lr=3e-4, warmup_steps=20, log_interval=10)


def pretrain_config() -> TrainConfig:
    """State autoencoder pre-training at paper scale (64 x 64 x 128 grid, 47K states; 2 GPUs in the paper)."""
    return TrainConfig(
        steps=100_000, global_batch=32, micro_batch=8, lr=3e-4, min_lr=3e-5, warmup_steps=1000, weight_decay=0.01,
        log_interval=50, checkpoint_interval=1000, eval_interval=1000, eval_batches=16, device="cuda", model="paper",
    )  # fmt: skip


def dynamics_cpu_config() -> TrainConfig:
    """ControlNet dynamics training at CPU size (set `pretrained` to the pretrain run's folder)."""
    return TrainConfig(steps=200, global_batch=4, micro_batch=2, lr=1e-4, warmup_steps=20, log_interval=10)


def dynamics_config() -> TrainConfig:
    """ControlNet dynamics training at paper scale (10K transitions; only the motion path trains)."""
    return TrainConfig(
        steps=50_000, global_batch=32, micro_batch=8, lr=1e-4, min_lr=1e-5, warmup_steps=500, weight_decay=0.01,
        log_interval=50, checkpoint_interval=1000, eval_interval=1000, eval_batches=16, device="cuda", model="paper",
    )  # fmt: skip


def vunet_cpu_config() -> TrainConfig:
    """The V-UNet baseline at CPU size, end to end (proves the code path)."""
    return TrainConfig(
        steps=200, global_batch=4, micro_batch=2, lr=3e-4, warmup_steps=20, log_interval=10, model="v-unet-cpu-small"
    )


def vunet_config() -> TrainConfig:
    """The V-UNet baseline at paper scale, end to end (no pre-training; the dynamics phase's data and length)."""
    return TrainConfig(
        steps=50_000, global_batch=32, micro_batch=8, lr=3e-4, min_lr=3e-5, warmup_steps=500, weight_decay=0.01,
        log_interval=50, checkpoint_interval=1000, eval_interval=1000, eval_batches=16, device="cuda",
        model="v-unet-paper",
    )  # fmt: skip


def pcgnn_cpu_config() -> TrainConfig:
    """The PC-GNN baseline at CPU size (2,000 points; proves the code path)."""
    return TrainConfig(
        steps=200, global_batch=4, micro_batch=2, lr=1e-4, warmup_steps=20, log_interval=10, model="pc-gnn-cpu-small"
    )


def pcgnn_config() -> TrainConfig:
    """The PC-GNN baseline at paper scale (a 15-step rollout per sample: a lower learning rate, clipped)."""
    return TrainConfig(
        steps=50_000, global_batch=32, micro_batch=8, lr=1e-4, min_lr=1e-5, warmup_steps=1000, weight_decay=0.0,
        log_interval=50, checkpoint_interval=1000, eval_interval=1000, eval_batches=16, device="cuda",
        model="pc-gnn-paper",
    )  # fmt: skip


PRESETS = {
    "toy": toy_config,
    "pretrain-cpu": pretrain_cpu_config,
    "pretrain": pretrain_config,
    "dynamics-cpu": dynamics_cpu_config,
    "dynamics": dynamics_config,
    "v-unet-cpu": vunet_cpu_config,
    "v-unet": vunet_config,
    "pc-gnn-cpu": pcgnn_cpu_config,
    "pc-gnn": pcgnn_config,
}
"""Named training configs: name -> function returning the TrainConfig."""


def load_config(name_or_json: str) -> TrainConfig:
    """A preset name, a path to a JSON file of TrainConfig fields, or an inline JSON object ('{...}').
    A JSON object with "preset": NAME starts from that preset; its other keys override fields."""
    text = str(name_or_json).strip()
    if text in PRESETS:
        return PRESETS[text]().validate()
    if not text.startswith("{") and not Path(text).is_file():
        raise ConfigError(
            f"--config {text!r}: expected a preset name ({', '.join(PRESETS)}), a JSON file or inline JSON"
        )
    source = "inline JSON" if text.startswith("{") else text
    data = read_json_object(text, "--config", "TrainConfig fields")
    base = data.pop("preset", None)
    if base is None:
        return TrainConfig.from_dict(data)
    if base not in PRESETS:
        raise ConfigError(f"--config {source}: unknown preset {base!r}; valid: {', '.join(PRESETS)}")
    return TrainConfig.from_dict({**PRESETS[base]().to_dict(), **data})


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _is_device(value: object) -> bool:
    return isinstance(value, str) and (value in ("cpu", "cuda") or (value.startswith("cuda:") and value[5:].isdigit()))
