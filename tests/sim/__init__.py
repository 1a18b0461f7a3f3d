"""Tests of hairbot.sim."""
