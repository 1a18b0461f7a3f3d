"""Learned volumetric hair dynamics (paper: "Hair Combing Dynamics Modeling"): the model interface
(`DynamicsModel.predict(states, motions)`), the identity model, and (in progress) the 3D VQ-VAE-2 state
autoencoder with the ControlNet motion branch and the baselines."""

from __future__ import annotations

from hairbot._lazy import lazy_exports

_WHERE = {
    "DynamicsModel": ".protocol",
    "IdentityDynamics": ".protocol",
    "Motions": ".protocol",
    "SimulatorDynamics": ".simulator",
}

__all__ = list(_WHERE)
__getattr__, __dir__ = lazy_exports(__name__, _WHERE, globals())
