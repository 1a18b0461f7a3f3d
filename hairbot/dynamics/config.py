"""Configuration of the learned volumetric dynamics model and its named presets.

Paper, appendix "Method Implementation": V0 = 64 x 64 x 128 -> V1 = 16 x 16 x 32 (D1 = 256) -> V2 = 8 x 8 x 16
(D2 = 512); embeddings projected to d = 32 and quantized with codebooks of 2048 entries at both levels; K = 16
key poses; contact radius 3 voxels. The paper leaves the residual widths, the motion path's widths and the
fusion's heads open: the values here are ours and documented per field.

`DynamicsModelConfig.preset(name)`: "paper", "cpu-small" (32 x 32 x 64 voxels of 10.5 mm over the same head
box as `GridConfig()`, narrow widths; for CPU training and tests of the pipeline) and "tiny" (unit tests); the
latent-editing baselines of each size: "v-film-<size>" (the V-FiLM motion path on the same autoencoder) and
"v-1layer-<size>" (the paper's hierarchy ablation V-1layer: one level, one codebook). The baselines that do not
edit a pre-trained latent space (V-UNet, PC-GNN) have their own configs: `hairbot.dynamics.baseline_config`.
`to_json()` / `from_json()` round-trip every field; unknown keys are rejected.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Literal

from hairbot.errors import ConfigError, require
from hairbot.state.grid import GridConfig
from hairbot.state.motion import MotionConfig

Conditioning = Literal["controlnet", "film"]
Output = Literal["absolute", "residual"]
"""How the motion edits the state latents: the paper's ControlNet path or the V-FiLM baseline."""


def _power_of_two_factor(fine: tuple[int, ...], coarse: tuple[int, ...]) -> int | None:
    """The one power-of-two factor >= 2 with fine = coarse * factor on every axis, or None."""
    if len(fine) != 3 or len(coarse) != 3 or min(coarse) < 1:
        return None
    factors = {f // c for f, c in zip(fine, coarse) if f % c == 0}
    if len(factors) != 1 or any(f % c for f, c in zip(fine, coarse)):
        return None
    factor = factors.pop()
    return factor if factor >= 2 and factor & (factor - 1) == 0 else None


@dataclass(kw_only=True, frozen=True)
class QuantizerConfig:
    """An EMA vector-quantized codebook (VQ-VAE appendix; VQ-VAE-2)."""

    num_codes: int = 2048
    """Codebook entries (paper: 2048 at both levels)."""
    decay: float = 0.99
    """EMA decay gamma of the code counts and sums."""
    epsilon: float = 1e-5
    """Laplace smoothing of the code counts."""
    dead_code_updates: int = 100
    """A code assigned nothing for this many consecutive updates is re-initialised from a random current
    encoder output; 0 turns restarts off."""

    def validate(self) -> QuantizerConfig:
        require(self, self.num_codes >= 2, "num_codes", ">= 2")
        require(self, 0.0 <= self.decay < 1.0, "decay", "a value in [0, 1)")
        require(self, math.isfinite(self.epsilon) and self.epsilon > 0, "epsilon", "a finite value > 0")
        require(self, self.dead_code_updates >= 0, "dead_code_updates", ">= 0")
        return self


@dataclass(kw_only=True, frozen=True)
class AutoencoderConfig:
    """The 3D VQ-VAE-2 state autoencoder (paper: "State Latent Space Pre-training")."""

    grid: GridConfig = GridConfig()
    """V0, the state grid the model reads and writes."""
    bottom_shape: tuple[int, int, int] = (16, 16, 32)
    """V1, resolution of h_bottom (grid.shape / a power of two)."""
    top_shape: tuple[int, int, int] = (8, 8, 16)
    """V2, resolution of h_top (bottom_shape / a power of two); unused when not hierarchical."""
    bottom_channels: int = 256
    """D1, channels of h_bottom."""
    top_channels: int = 512
    """D2, channels of h_top."""
    embed_dim: int = 32
    """d, channels the embeddings are projected to before quantization."""
    residual_blocks: int = 2
    """Residual blocks after each encoder and before each decoder's up-sampling (ours, as VQ-VAE-2)."""
    residual_channels: int = 64
    """Hidden width of a residual block at the bottom level; the top level uses twice it (ours)."""
    bottom_codes: QuantizerConfig = QuantizerConfig()
    """Bottom-level codebook."""
    top_codes: QuantizerConfig = QuantizerConfig()
    """Top-level codebook."""
    hierarchical: bool = True
    """False: the single-level VQ ablation (no top encoder or codebook)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "bottom_shape", tuple(int(s) for s in self.bottom_shape))
        object.__setattr__(self, "top_shape", tuple(int(s) for s in self.top_shape))

    @property
    def bottom_factor(self) -> int:
        """V0 / V1 per axis."""
        return self.grid.shape[0] // self.bottom_shape[0]

    @property
    def top_factor(self) -> int:
        """V1 / V2 per axis."""
        return self.bottom_shape[0] // self.top_shape[0]

    def validate(self) -> AutoencoderConfig:
        self.grid.validate()
        factor = _power_of_two_factor(self.grid.shape, self.bottom_shape)
        require(self, factor is not None, "bottom_shape", f"grid.shape {self.grid.shape} / a power of two >= 2")
        if self.hierarchical:
            factor = _power_of_two_factor(self.bottom_shape, self.top_shape)
            require(self, factor is not None, "top_shape", f"bottom_shape {self.bottom_shape} / a power of two >= 2")
        stages = int(math.log2(self.bottom_factor))
        require(
            self,
            self.bottom_channels >= 2**stages and self.bottom_channels % 2**stages == 0,
            "bottom_channels",
            f"a multiple of {2**stages} (one halving per up-sampling stage)",
        )
        top_stages = int(math.log2(self.top_factor)) if self.hierarchical else 0
        require(
            self,
            self.top_channels >= 2**top_stages and self.top_channels % 2**top_stages == 0,
            "top_channels",
            f"a multiple of {2**top_stages}",
        )
        require(self, self.embed_dim >= 1, "embed_dim", ">= 1")
        require(self, self.residual_blocks >= 0, "residual_blocks", ">= 0")
        require(self, self.residual_channels >= 1, "residual_channels", ">= 1")
        self.bottom_codes.validate()
        self.top_codes.validate()
        return self


@dataclass(kw_only=True, frozen=True)
class ControlNetConfig:
    """The trainable motion path (paper: "Dynamics: Action-conditioned State Editing")."""

    motion: MotionConfig = MotionConfig()
    """K key poses and the contact radius of the motion map [X, Y, Z, K, 2] it reads."""
    conditioning: Conditioning = "controlnet"
    """"controlnet": the paper's method; "film": the V-FiLM baseline (1-D motion embedding, per-channel affine)."""
    motion_channels: int = 32
    """Width of the first, resolution-keeping motion encoder: a 1^3 convolution of the 2K map channels (ours)."""
    motion_blocks: int = 1
    """3^3 residual blocks of the first motion encoder after its 1^3 convolution (ours)."""
    fusion_heads: int = 8
    """Attention heads of the voxel-aligned fusion at both levels (ours; must divide D1 and D2)."""
    fusion_window: int = 3
    """Neighbourhood edge of the fusion: a state voxel attends to window^3 motion voxels around it (odd)."""
    film_channels: int = 256
    """Width of V-FiLM's 1-D motion embedding (ours)."""
    output: Output = "absolute"
    """"absolute": the decoded edit is the prediction (the paper); "residual": the current state plus the change
    the edit makes to the autoencoder's reconstruction of it (ours, `hairbot.dynamics.residual`)."""

    def validate(self) -> ControlNetConfig:
        self.motion.validate()
        require(self, self.conditioning in ("controlnet", "film"), "conditioning", "'controlnet' or 'film'")
        require(self, self.motion_channels >= 1, "motion_channels", ">= 1")
        require(self, self.motion_blocks >= 0, "motion_blocks", ">= 0")
        require(self, self.fusion_heads >= 1, "fusion_heads", ">= 1")
        require(self, self.fusion_window >= 1 and self.fusion_window % 2 == 1, "fusion_window", "an odd int >= 1")
        require(self, self.film_channels >= 1, "film_channels", ">= 1")
        require(self, self.output in ("absolute", "residual"), "output", "'absolute' or 'residual'")
        return self


@dataclass(kw_only=True, frozen=True)
class DynamicsModelConfig:
    """The whole learned dynamics model: the pre-trained autoencoder and the motion path editing its latents."""

    autoencoder: AutoencoderConfig = AutoencoderConfig()
    """Phase 1, the state autoencoder (frozen in phase 2)."""
    controlnet: ControlNetConfig = ControlNetConfig()
    """Phase 2, the motion path."""

    @property
    def grid(self) -> GridConfig:
        """The grid of the states the model reads and predicts."""
        return self.autoencoder.grid

    @property
    def motion(self) -> MotionConfig:
        """The motion maps the model reads."""
        return self.controlnet.motion

    def validate(self) -> DynamicsModelConfig:
        self.autoencoder.validate()
        self.controlnet.validate()
        ae, cn = self.autoencoder, self.controlnet
        if cn.conditioning == "controlnet":
            heads = cn.fusion_heads
            require(cn, ae.bottom_channels % heads == 0, "fusion_heads", f"a divisor of D1 = {ae.bottom_channels}")
            if ae.hierarchical:
                require(cn, ae.top_channels % heads == 0, "fusion_heads", f"a divisor of D2 = {ae.top_channels}")
        return self

    @staticmethod
    def preset(name: str) -> DynamicsModelConfig:
        """A named preset: see `PRESETS`."""
        try:
            return PRESETS[name]()
        except KeyError:
            raise ConfigError(f"unknown dynamics model preset {name!r}; valid: {', '.join(PRESETS)}") from None

    def replace(self, **changes: Any) -> DynamicsModelConfig:
        """A validated copy with top-level fields replaced."""
        return dataclasses.replace(self, **changes).validate()

    def to_json(self) -> dict:
        """Every field as plain JSON values (nested dicts, lists for tuples)."""
        return _to_json(self)

    @classmethod
    def from_json(cls, data: dict) -> DynamicsModelConfig:
        """Inverse of `to_json`; raises ConfigError naming any unknown or ill-typed key."""
        config = _from_json(cls, data, cls.__name__)
        try:
            return config.validate()
        except TypeError as exc:  # a value of the wrong type meets a comparison in validate()
            raise ConfigError(f"{cls.__name__}: a value has the wrong type ({exc})") from None


_NESTED = {
    "grid": GridConfig,
    "motion": MotionConfig,
    "autoencoder": AutoencoderConfig,
    "controlnet": ControlNetConfig,
    "bottom_codes": QuantizerConfig,
    "top_codes": QuantizerConfig,
}
"""Fields that hold a nested config, by name."""


def _to_json(config: object) -> dict:
    out = {}
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if dataclasses.is_dataclass(value):
            value = _to_json(value)
        elif isinstance(value, tuple):
            value = list(value)
        out[f.name] = value
    return out


def _from_json(cls: type, data: object, where: str) -> Any:
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a JSON object, got {type(data).__name__}")
    names = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(data) - set(names))
    if unknown:
        raise ConfigError(f"{where}: unknown keys {unknown}; valid: {', '.join(names)}")
    values = {}
    for key, value in data.items():
        if key in _NESTED:
            value = _from_json(_NESTED[key], value, f"{where}.{key}")
        elif isinstance(value, list):
            value = tuple(value)
        values[key] = value
    try:
        return cls(**values)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{where}: {exc}") from None


def paper() -> DynamicsModelConfig:
    """The paper's sizes: V0 64 x 64 x 128, V1 16 x 16 x 32 (D1 256), V2 8 x 8 x 16 (D2 512), d 32, 2048 codes at
    both levels, K 16, contact radius 3 voxels."""
    return DynamicsModelConfig().validate()


CPU_SMALL_GRID = GridConfig(shape=(32, 32, 64), voxel_m=2 * GridConfig().voxel_m, origin_m=GridConfig().origin_m)
"""The "cpu-small" grid: half the paper's resolution (10.5 mm voxels) over the same head box."""


def cpu_small() -> DynamicsModelConfig:
    """32 x 32 x 64 voxels over `GridConfig()`'s box -> 8 x 8 x 16 (D1 32) -> 4 x 4 x 8 (D2 64), d 16, 512 / 256
    codes; the contact radius is 1.5 of these voxels, the paper's 15.75 mm."""
    codes = QuantizerConfig(num_codes=512, dead_code_updates=50)
    return DynamicsModelConfig(
        autoencoder=AutoencoderConfig(
            grid=CPU_SMALL_GRID,
            bottom_shape=(8, 8, 16),
            top_shape=(4, 4, 8),
            bottom_channels=32,
            top_channels=64,
            embed_dim=16,
            residual_blocks=2,
            residual_channels=16,
            bottom_codes=codes,
            top_codes=dataclasses.replace(codes, num_codes=256),
        ),
        controlnet=ControlNetConfig(
            motion=MotionConfig(contact_radius_voxels=1.5),
            motion_channels=8,
            fusion_heads=4,
            film_channels=64,
        ),
    ).validate()


def cpu_small_residual() -> DynamicsModelConfig:
    """`cpu_small` predicting by residual decoding (`ControlNetConfig.output`); same autoencoder, so a cpu-small
    pretrain run serves it."""
    base = cpu_small()
    return dataclasses.replace(base, controlnet=dataclasses.replace(base.controlnet, output="residual")).validate()


TINY_GRID = GridConfig(shape=(8, 8, 16), voxel_m=0.04, origin_m=(-0.16, -0.16, -0.5))
"""The "tiny" grid of the unit tests: 8 x 8 x 16 voxels of 4 cm."""


def tiny() -> DynamicsModelConfig:
    """8 x 8 x 16 voxels -> 4 x 4 x 8 (D1 8) -> 2 x 2 x 4 (D2 16), d 4, 16 / 8 codes, K 4: unit tests."""
    return DynamicsModelConfig(
        autoencoder=AutoencoderConfig(
            grid=TINY_GRID,
            bottom_shape=(4, 4, 8),
            top_shape=(2, 2, 4),
            bottom_channels=8,
            top_channels=16,
            embed_dim=4,
            residual_blocks=1,
            residual_channels=4,
            bottom_codes=QuantizerConfig(num_codes=16, dead_code_updates=5),
            top_codes=QuantizerConfig(num_codes=8, dead_code_updates=5),
        ),
        controlnet=ControlNetConfig(
            motion=MotionConfig(num_poses=4, contact_radius_voxels=1.0),
            motion_channels=4,
            fusion_heads=2,
            film_channels=8,
        ),
    ).validate()


def film(base: DynamicsModelConfig) -> DynamicsModelConfig:
    """The V-FiLM baseline of a size: `base` with the FiLM motion path (its autoencoder unchanged, so the same
    pretrain run serves both)."""
    return base.replace(controlnet=dataclasses.replace(base.controlnet, conditioning="film"))


def one_level(base: DynamicsModelConfig, shape: tuple[int, int, int], channels: int, residual: int, codes: int):
    """The V-1layer ablation of a size (paper, appendix "Ablation Study on Hierarchical Model Structure"): no
    bottom level; V0 is encoded straight to the top level's resolution `shape` with `channels` (D2), one codebook
    of `codes` entries (the paper: 8 x 8 x 16, d 32, 4096 codes), the motion path editing it there."""
    ae = base.autoencoder
    single = dataclasses.replace(
        ae,
        bottom_shape=shape,
        bottom_channels=channels,
        residual_channels=residual,
        bottom_codes=dataclasses.replace(ae.bottom_codes, num_codes=codes),
        hierarchical=False,
    )
    return base.replace(autoencoder=single)


PRESETS = {
    "paper": paper,
    "cpu-small": cpu_small,
    "tiny": tiny,
    "cpu-small-residual": cpu_small_residual,
    "v-film-paper": lambda: film(paper()),
    "v-film-cpu-small": lambda: film(cpu_small()),
    "v-film-tiny": lambda: film(tiny()),
    "v-1layer-paper": lambda: one_level(paper(), (8, 8, 16), 512, 128, 4096),
    "v-1layer-cpu-small": lambda: one_level(cpu_small(), (4, 4, 8), 64, 32, 512),
    "v-1layer-tiny": lambda: one_level(tiny(), (2, 2, 4), 16, 8, 16),
}
"""Dynamics model presets by name: functions returning a validated `DynamicsModelConfig`. V-1layer's widths
at the smaller sizes follow the paper's (the single level takes the top level's resolution and width, D2, with
twice the top codebook's entries); its residual width is that of the top level (2 x residual_channels)."""
