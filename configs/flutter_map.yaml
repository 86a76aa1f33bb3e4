# The garden-hose instability (beyond the thesis): critical flow velocity u_cf of the articulated
# cantilevered pipe (Benjamin 1961; N = 16 joints, e = 1/2) against the mass ratio beta, for a
# horizontal pipe (gamma = 0) and hanging ones (gamma = 10 ... 50), with every stability crossing in
# u <= 20 (the S-shaped jumps of u_cf(beta) and the restabilization windows).
name: flutter_map
model: articulated
n_joints: 16
grid:
  beta: {start: 0.02, stop: 0.98, num: 49}
  gamma: {values: [0.0, 10.0, 20.0, 30.0, 40.0, 50.0]}
compute: [critical_flow]
critical_flow: {u_max: 20, samples: 200, max_crossings: 4}
plot:
  title: "The garden-hose instability: critical flow velocity $u_{\\mathrm{cf}}(\\beta)$ of the articulated pipe ($N = 16$ joints, no damping)"
output: sweeps/flutter_map.h5
