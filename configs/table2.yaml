# The paper's Table 2 experiment: one stride from each apex state of its domain,
# y_h in [r0, 2 r0], xdot_h in [-10 r0, 10 r0] m/s, phi_td in [-45, 45] deg,
# with the RHex leg (m = 1.5 kg, r0 = 0.19 m, EI = 2.7859 N m^2) and the paper's
# model (no toe -> rolling re-entry).  The paper does not give its sampling; this grid
# is dense enough that doubling every axis moves the mean PE by 0.03 percentage points
# (tests/test_configs.py checks < 0.1).
name: table2
params: {mass: 1.5, r0: 0.19, EI: 2.7859, g: 9.81}
model: {toe_to_rolling: false, fall_height: 0.05, t_max: 5.0}
solver: {integrator: fast, rtol: 1.0e-10, atol: 1.0e-12}
grid:
  height: {start: 1.0, stop: 2.0, num: 41, scale: r0}
  speed: {start: -10, stop: 10, num: 41, scale: r0}
  angle: {start: -45, stop: 45, num: 37}
