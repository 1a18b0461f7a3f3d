"""Tests of hairbot.dynamics."""
