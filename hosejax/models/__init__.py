"""Tube models: pure, jittable functions of a state and a parameter pytree (no I/O)."""
