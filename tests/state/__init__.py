"""Tests of hairbot.state."""
