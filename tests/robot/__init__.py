"""Tests of hairbot.robot."""
