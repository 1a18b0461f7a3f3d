"""Every learned dynamics model config by preset name and by architecture: the one registry that training
(`TrainConfig.model`), building (`hairbot.dynamics.weights.build_model`) and saved files (`config.json`'s
"architecture") share.

    architecture      config class             networks (`build_model`)                  trained by
    latent-editing    DynamicsModelConfig      ControlNet (dymo), V-FiLM, V-1layer       pretrain, then dynamics
    v-unet            VUNetConfig              V-UNet                                    v-unet (end to end)
    pc-gnn            PointGNNConfig           PC-GNN                                    pc-gnn (end to end)
"""

from __future__ import annotations

from typing import Union

from hairbot.dynamics.baseline_config import BASELINE_PRESETS, PointGNNConfig, VUNetConfig
from hairbot.dynamics.config import PRESETS as EDITING_PRESETS
from hairbot.dynamics.config import DynamicsModelConfig
from hairbot.errors import ConfigError

ModelConfig = Union[DynamicsModelConfig, VUNetConfig, PointGNNConfig]
"""Any learned dynamics model's config."""

ARCHITECTURES: dict[str, type] = {
    "latent-editing": DynamicsModelConfig,
    "v-unet": VUNetConfig,
    "pc-gnn": PointGNNConfig,
}
"""Architecture name (config.json's "architecture"; absent in files of before the baselines: latent-editing)
-> its config class."""

PRESETS = {**EDITING_PRESETS, **BASELINE_PRESETS}
"""Every model preset by name: functions returning a validated config of one of `ARCHITECTURES`."""


def model_preset(name: str) -> ModelConfig:
    """The named preset's config; ConfigError listing the valid names."""
    try:
        make = PRESETS[name]
    except KeyError:
        raise ConfigError(f"unknown dynamics model preset {name!r}; valid: {', '.join(PRESETS)}") from None
    return make()


def architecture_of(config: ModelConfig) -> str:
    """The architecture name of a config."""
    for name, kind in ARCHITECTURES.items():
        if type(config) is kind:
            return name
    raise ConfigError(f"expected a dynamics model config ({', '.join(c.__name__ for c in ARCHITECTURES.values())}), "
                      f"got {type(config).__name__}")  # fmt: skip


def config_from_json(architecture: str, data: object) -> ModelConfig:
    """The config of `architecture` from its JSON form; ConfigError for an unknown architecture or bad fields."""
    if not isinstance(architecture, str) or architecture not in ARCHITECTURES:
        raise ConfigError(f"unknown architecture {architecture!r}; valid: {', '.join(ARCHITECTURES)}")
    return ARCHITECTURES[architecture].from_json(data)
