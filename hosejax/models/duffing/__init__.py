"""The forced Duffing oscillator x'' + δx' + ax + bx³ = F (the docs' "Add a model" example)."""
