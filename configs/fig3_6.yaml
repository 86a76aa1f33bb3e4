# Fig 3.6: equilibrium surfaces over (u0, xi), (3.49); the saddle-node curve along u0.
name: fig3_6
description: "Fig 3.6: equilibrium surfaces over (u0, xi), parameters (3.49)"
model: tube3
params: {rho: 11.0, F1: 2.0}
grid:
  u0: {start: 0.01, stop: 1.0, num: 200}
  xi: {start: 0.01, stop: 15.0, num: 150}
compute: [equilibria, stability, folds]
fold_axis: u0
plot: {kind: equilibrium_surface, title: "Fig 3.6: equilibrium surfaces over ($u_0$, $\\xi$), parameters (3.49)"}
