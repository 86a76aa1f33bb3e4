# Inverse problem: which stretch stiffness xi puts the saddle-node of the 3-point tube at u0 = 0.5?
# (rho = 11, the other parameters at the thesis defaults (3.49).) Confirm with:
#   hosejax scan --axis u0 --from 0.2 --to 1 --rho 11 --xi <fitted xi>
name: fold_at_half
model: tube3
params: {rho: 11.0}                       # fixed values; thesis defaults for the rest
free:                                     # parameters to fit, kept in their bounds by a sigmoid
  xi: {init: 1.0, min: 0.1, max: 10.0}
target_fold: {axis: u0, value: 0.5}       # looked for in [value/4, 4 value] unless range: [a, b]
optimizer: {name: adam, learning_rate: 0.05, steps: 500}
output: sweeps/fold_at_half.yaml
