# Fig 3.1: trajectories of the 3-point tube, parameters (3.40) (u0 = 0.5), x0 = 0 and x'0 from 10 to -25.
# They settle on the stable foci near 8.0068 and -2.3093; the fastest negative starts run into the
# singular point x = -(A+1)/(beta Z) = -69.7 of (3.38).
name: fig3_1
description: "Fig 3.1: trajectories x(tau), x0 = 0, x'0 from 10 to -25, parameters (3.40)"
model: tube3
params: {u0: 0.5}
compute: [equilibria, stability, trajectories]
trajectories:
  t1: 5.0
  saveat: {num: 501}
  x0: {values: [0.0]}
  xdot0: {start: 10.0, stop: -25.0, num: 36}
  rtol: 1e-10
  atol: 1e-10
plot:
  title: "Fig 3.1: trajectories $x(\\tau)$ from $x(0) = 0$, $x'(0)$ from 10 to $-25$, parameters (3.40)"
