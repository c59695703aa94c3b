"""Evaluators: the exact power-flow solver and the tabulated loss surfaces (loss tables and their cache)."""
