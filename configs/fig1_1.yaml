# Fig 1.1: the harmonic oscillator (m = k = 1), variational integrator (1.23) vs forward Euler (1.20),
# h = 0.5, 1000 steps from (x0, v0) = (0, 1).
name: fig1_1
description: "Fig 1.1: oscillator, variational integrator vs Euler, h = 0.5"
model: oscillator
params: {m: 1.0, k: 1.0}
integrate: {h: 0.5, steps: 1000, x0: 0.0, v0: 1.0, schemes: [variational, euler]}
plot: {kind: vi_trajectory}
