# Steps to fall of the C-Pod's toe gait (damping 0.3 N s/m, hip torque -0.0671 N m,
# -30 deg; apex 0.3349 m, -1.2779 m/s) under linear feedback of the angle and the
# torque placing both closed-loop eigenvalues at 0.3 (docs/gaits.md).  Without toe ->
# rolling re-entry, on purpose: the gait exists only in the paper's model without it
# (with it, its stride rolls onto the arc), so this is a map of that model.
name: survival-cpod-toe-placed
model: {kind: cpod, toe_to_rolling: false}
params: {damping: 0.3, hip_torque: -0.0671}
run:
  strides: 24
  controller:
    kind: linear
    height0: 0.3349145671581932
    speed0: -1.277891478734713
    angle0: -30.0
    torque0: -0.0671
    k_angle_height: -166.8658634
    k_angle_speed: -6.31552164
    k_torque_height: -8.807074766
    k_torque_speed: 1.237493193
grid:
  height: {start: 0.30, stop: 0.40, num: 41}
  speed: {start: -1.8, stop: -0.8, num: 41}
  angle: [-30.0]
