# Refinement study of the m-point tube (thesis §4, never analysed there): how the equilibria, their
# stability and the x = 0 stability threshold in u0 change with the number of segments n, at fixed
# segment length h (the tube grows with n) and at fixed length L = n0 h (h = L/n shrinks).
name: mpoint_refinement
description: "m-point tube (§4): equilibria and stability against the number of segments"
model: mpoint
study: refinement
n_segments: [2, 3, 4, 5, 6, 8]
scalings: [fixed_h, fixed_length]
mu_closure: uniform
grid:
  u0: {start: 0.01, stop: 1.0, num: 100}
search: {starts: 256, max_roots: 128}
