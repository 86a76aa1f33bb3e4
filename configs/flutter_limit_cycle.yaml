# The flapping hose: nonlinear runs of the articulated pipe (N = 4 joints, beta = 0.2, horizontal)
# from near the straight state, across its flutter boundary u_cf = 5.2150. Below u_cf the motion decays;
# above, it settles on a limit cycle whose amplitude grows like sqrt(u - u_cf) and whose frequency at
# onset is the linear flutter frequency omega = 12.599.
name: flutter_limit_cycle
model: articulated
n_joints: 4
params: {beta: 0.2}
grid:
  u: {start: 5.0, stop: 6.0, num: 6}
compute: [critical_flow, limit_cycle]
critical_flow: {u_max: 12, samples: 120}
limit_cycle: {t1: 300, samples: 3001}
plot:
  title: "The flapping hose: the articulated pipe ($N = 4$ joints, $\\beta = 0.2$, horizontal) past its flutter boundary"
output: sweeps/flutter_limit_cycle.h5
