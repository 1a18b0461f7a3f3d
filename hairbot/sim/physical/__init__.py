"""Cosserat strands for the `physical` preset: material frames and rest Darboux vectors (`frames`), the rod
arrays and their step (`rods`), energies (`energy`) and the converged references the tests and
tools/bench_peers.py compare against (`reference`)."""

__all__: list[str] = []
