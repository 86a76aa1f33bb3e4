# Fig 3.2: real-valued equilibria of the 3-point tube as the inflow speed u0 goes from 0 to 2, (3.49).
name: fig3_2
description: "Fig 3.2: equilibria of the 3-point tube vs u0, parameters (3.49)"
model: tube3
grid:
  u0: {start: 0.0, stop: 2.0, num: 2001}
compute: [equilibria, folds]
plot:
  title: "Fig 3.2: real equilibria of the 3-point tube against the inflow speed $u_0$, parameters (3.49)"
