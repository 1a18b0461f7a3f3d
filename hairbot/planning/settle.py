"""Settle a hairstyle under gravity: moved to the simulator layer, `hairbot.sim.settle` (the dataset generator
settles its start state with it too); these names stay importable from here."""

from hairbot.sim.settle import SETTLE_DAMPING, SETTLE_S, SETTLE_SPEED_M_S, SettledHair, settle_hair, settle_strands

__all__ = ["SETTLE_DAMPING", "SETTLE_S", "SETTLE_SPEED_M_S", "SettledHair", "settle_hair", "settle_strands"]
