"""Tests of hairbot.data."""
