"""Tests of hairbot.executors."""
