"""Tests of hairbot.scene."""
