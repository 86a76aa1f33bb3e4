"""Time integration: trajectory ensembles (diffrax) and variational integrators (thesis §1)."""
