# Fig 3.8: stability surface of the upper equilibrium (branch 1, the largest root) over (u0, xi).
name: fig3_8
description: "Fig 3.8: Re r of the upper equilibrium (branch 1) over (u0, xi), (3.49)"
model: tube3
grid:
  u0: {start: 0.01, stop: 1.0, num: 200}
  xi: {start: 0.0, stop: 15.0, num: 150}
compute: [equilibria, stability]
plot: {kind: stability_surface, branches: [1], title: "Fig 3.8: Re $r$ of the upper equilibrium (branch 1) over ($u_0$, $\\xi$), (3.49)"}
