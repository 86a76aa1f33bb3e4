"""Inverse problems: gradients through equilibria, folds and stability thresholds; fits with optax."""
