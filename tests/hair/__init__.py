"""Tests of hairbot.hair."""
