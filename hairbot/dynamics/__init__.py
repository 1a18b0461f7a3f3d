"""Learned volumetric hair dynamics (paper: "Hair Combing Dynamics Modeling"): the model interface
(`DynamicsModel.predict(states, motions)`), the identity model, and the learned model: the 3D VQ-VAE-2 state
autoencoder with the ControlNet motion path and the V-FiLM baseline (`LearnedDynamics`, saved as safetensors +
config.json)."""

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
