# Inverse problem: fit xi and rho of the 3-point tube to measured equilibria (configs/data/, a
# synthetic "measurement" made at xi = 2, rho = 9 with Gaussian noise of sigma = 0.02: see its header).
# Each row is assigned to the nearest model equilibrium at the initial values and followed from there.
name: fit_equilibria
params: {rho: 9.0}
model: tube3
free:
  xi: {init: 1.0, min: 0.1, max: 10.0}
data: data/equilibria_xi2.csv             # columns: parameters of each row (u0), positions (x), sigma
optimizer: {name: adam, learning_rate: 0.05, steps: 300}
output: sweeps/fit_equilibria.yaml
