# Fig 3.9: stability surfaces of x0 = 0 (branch 0) and of the branch that passes through x = 0
# (branch 1) over (u0, xi); they meet on the plane Re r = 0 where branch 1 crosses x = 0.
name: fig3_9
description: "Fig 3.9: Re r of x0 = 0 (branch 0) and branch 1 over (u0, xi), (3.49)"
model: tube3
grid:
  u0: {start: 0.01, stop: 1.0, num: 200}
  xi: {start: 0.0, stop: 15.0, num: 150}
compute: [equilibria, stability]
plot: {kind: stability_surface, branches: [0, 1], title: "Fig 3.9: Re $r$ of $x_0 = 0$ (branch 0) and branch 1 over ($u_0$, $\\xi$), (3.49)"}
