"""Learned volumetric hair dynamics (paper: "Hair Combing Dynamics Modeling"): the model interface
(`DynamicsModel.predict(states, motions)`), the identity model, and the learned models (`LearnedDynamics`, saved
as safetensors + config.json): the 3D VQ-VAE-2 state autoencoder with the ControlNet motion path, and the
baselines V-FiLM, V-1layer (single-level VQ), V-UNet and PC-GNN (presets: `hairbot.dynamics.presets`)."""

from __future__ import annotations

from hairbot._lazy import lazy_exports

_WHERE = {
    "DynamicsModel": ".protocol",
    "IdentityDynamics": ".protocol",
    "Motions": ".protocol",
    "SimulatorDynamics": ".simulator",
    "SimulatorConfig": ".simulator",
    "AutoencoderConfig": ".config",
    "ControlNetConfig": ".config",
    "DynamicsModelConfig": ".config",
    "QuantizerConfig": ".config",
    "VectorQuantizer": ".quantize",
    "HairAutoencoder": ".autoencoder",
    "VoxelCrossAttention": ".fusion",
    "LatentEditor": ".editing",
    "ControlNetDynamics": ".controlnet",
    "FiLMDynamics": ".film",
    "VUNetConfig": ".baseline_config",
    "PointGNNConfig": ".baseline_config",
    "model_preset": ".presets",
    "DynamicsNetwork": ".network",
    "VUNetDynamics": ".vunet",
    "PointGNNDynamics": ".pcgnn",
    "PointLossConfig": ".point_losses",
    "LossConfig": ".losses",
    "hair_losses": ".losses",
    "LearnedDynamics": ".learned",
    "WeightFileError": ".weights",
    "build_model": ".weights",
    "load_model": ".weights",
    "save_model": ".weights",
}

__all__ = list(_WHERE)
__getattr__, __dir__ = lazy_exports(__name__, _WHERE, globals())
