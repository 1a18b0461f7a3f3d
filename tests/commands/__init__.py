"""Tests of the hairbot command line (hairbot.cli, hairbot.commands)."""
