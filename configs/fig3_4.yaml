# Fig 3.4: alpha (the tube's linear density) from 0.01 to 100 at u0 = 1: nothing moves, nothing changes.
name: fig3_4
description: "Fig 3.4: equilibria and stability vs alpha, (3.49) with u0 = 1"
model: tube3
params: {u0: 1.0}
grid:
  alpha: {start: 0.01, stop: 100.0, num: 1000, spacing: log}
compute: [equilibria, stability]
plot:
  title: "Fig 3.4: equilibria and stability against the tube's linear density $\\alpha$, (3.49) with $u_0 = 1$ m/s"
