# Fig 3.3: equilibria and the real parts of their characteristic roots, u0 from 0.01 to 0.5, (3.49).
name: fig3_3
description: "Fig 3.3: equilibria and stability vs u0, parameters (3.49)"
model: tube3
grid:
  u0: {start: 0.01, stop: 0.5, num: 1000}
compute: [equilibria, stability, folds]
plot:
  title: "Fig 3.3: equilibria and the real parts of their characteristic roots against $u_0$, parameters (3.49)"
