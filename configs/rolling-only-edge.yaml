# The corner of the paper's Table 2 domain where strides lose the most energy
# (apex 2 r0, touchdown angle 45 deg), densely: the largest loss a rolling-only
# stride can have in that domain, to set beside the paper's 5.92 %.
#   cpod sweep configs/rolling-only-edge.yaml && cpod report results/rolling-only-edge
name: rolling-only-edge
grid:
  height: {start: 1.96, stop: 2.0, num: 5, scale: r0}
  speed: {start: 0, stop: 10, num: 1001, scale: r0}
  angle: {start: 41, stop: 45, num: 9}
