# Steps to fall of the full C-Pod (damping 1 N s/m, hip torque 0.02 N m, toe -> rolling
# re-entry) under Raibert's speed control around its periodic gait at 30 deg (apex
# 0.4046 m, 0.6264 m/s; configs/gaits-cpod-damped.yaml): 24-stride runs from a grid of
# apex heights and speeds.  docs/gaits.md compares it with the other controllers.
name: survival-cpod-raibert
model: {kind: cpod, toe_to_rolling: true}
params: {damping: 1.0, hip_torque: 0.02}
run:
  strides: 24
  controller: {kind: raibert, angle0: 30.0, gain: 40.0, target_speed: 0.6263822}
grid:
  height: {start: 0.36, stop: 0.46, num: 41}
  speed: {start: 0.2, stop: 1.2, num: 41}
  angle: [30.0]
