"""Tests of hairbot; the folders mirror the package (tests/sim for hairbot/sim, ...)."""
