# Sampling instead of a grid: 20000 Latin-hypercube points over the Table 2 domain
# (method may also be random or sobol; seed makes the sample reproducible).
name: sample-lhs
sample:
  method: lhs
  n: 20000
  seed: 1
  ranges:
    height: {start: 1.0, stop: 2.0, scale: r0}
    speed: {start: -10, stop: 10, scale: r0}
    angle: [-45, 45]
