# All four of (u0, xi, rho, F1) at once: 32^4 = 1,048,576 points; hosejax plot draws 2-D slices.
name: surface4d
description: "Equilibria and stability over (u0, xi, rho, F1), the rest (3.49)"
model: tube3
grid:
  u0: {start: 0.01, stop: 1.0, num: 32}
  xi: {start: 0.01, stop: 15.0, num: 32}
  rho: {start: 3.0, stop: 20.0, num: 32}
  F1: {start: 0.5, stop: 4.0, num: 32}
compute: [equilibria, stability, folds]
fold_axis: u0
plot: {title: "Equilibria and stability over ($u_0$, $\\xi$, $\\rho$, $F_1$), the rest (3.49)"}
