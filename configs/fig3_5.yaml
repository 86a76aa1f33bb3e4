# Fig 3.5: the stiffness xi from 0.01 to 150 at u0 = 1: x0 = 0 becomes stable past xi = 65.865.
name: fig3_5
description: "Fig 3.5: equilibria and stability vs xi, (3.49) with u0 = 1"
model: tube3
params: {u0: 1.0}
grid:
  xi: {start: 0.01, stop: 150.0, num: 1500}
compute: [equilibria, stability, folds]
plot:
  title: "Fig 3.5: equilibria and stability against the stretch stiffness $\\xi$, (3.49) with $u_0 = 1$ m/s"
