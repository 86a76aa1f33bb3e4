# Fig 3.7: equilibrium surfaces over (u0, rho), (3.49); the saddle-node curve along u0.
name: fig3_7
description: "Fig 3.7: equilibrium surfaces over (u0, rho), parameters (3.49)"
model: tube3
grid:
  u0: {start: 0.01, stop: 1.0, num: 200}
  rho: {start: 3.0, stop: 20.0, num: 150}
compute: [equilibria, folds]
fold_axis: u0
plot: {title: "Fig 3.7: equilibrium surfaces over ($u_0$, $\\rho$), parameters (3.49)"}
