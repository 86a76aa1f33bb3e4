# Fig 1.3: explicit Euler (1.40) on the particle on the unit circle (1.39), L = 0, h = 0.1, 58 steps,
# starting at (x0, y0) = (1, 0) with unit speed (the thesis does not give the initial velocity).
name: fig1_3
description: "Fig 1.3: explicit Euler on the circle, h = 0.1, 58 steps"
model: circle
params: {m: 1.0, k: 1.0, L: 0.0}
integrate: {h: 0.1, steps: 58, theta0: 0.0, omega0: 1.0, schemes: [euler]}
plot: {kind: vi_trajectory}
