# Fig 1.5: energy of RK4 (1.41)-(1.45) vs the polar variational integrator (1.72) on the circle, L = 0,
# h = 0.5, 20 000 steps from (1, 0) with unit speed.
name: fig1_5
description: "Fig 1.5: total energy on the circle, RK4 vs variational integrator"
model: circle
params: {m: 1.0, k: 1.0, L: 0.0}
integrate: {h: 0.5, steps: 20000, theta0: 0.0, omega0: 1.0, schemes: [rk4, polar]}
plot: {kind: vi_energy}
