# Fig 1.6: the potential centred at (L, 0) = (1, 0): the variational integrator (1.72) swings like a
# pendulum in the positive-x half; its energy oscillates without drift (rolling mean over 100 steps).
name: fig1_6
description: "Fig 1.6: circle with the potential centred at (1, 0), variational integrator, h = 0.5"
model: circle
params: {m: 1.0, k: 1.0, L: 1.0}
integrate: {h: 0.5, steps: 20000, theta0: 0.0, omega0: 1.0, schemes: [polar], rolling_window: 100}
plot: {kind: vi}
