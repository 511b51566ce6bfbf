# Steps to fall of the full C-Pod of configs/survival-cpod-raibert.yaml under the best
# controller docs/gaits.md found: linear feedback of the angle and the hip torque with
# both closed-loop eigenvalues placed at 0.3 (cpod.gait.feedback.design_feedback,
# method "place", poles (0.3, 0.3001), about the gait at 30 deg; its gains to 10
# digits, as the design gives them).
name: survival-cpod-placed
model: {kind: cpod, toe_to_rolling: true}
params: {damping: 1.0, hip_torque: 0.02}
run:
  strides: 24
  controller:
    kind: linear
    height0: 0.40455733246614733
    speed0: 0.6263821673738342
    angle0: 30.0
    torque0: 0.02
    k_angle_height: 210.457088
    k_angle_speed: -7.409941684
    k_torque_height: 23.80267754
    k_torque_speed: 1.881678346
grid:
  height: {start: 0.36, stop: 0.46, num: 41}
  speed: {start: 0.2, stop: 1.2, num: 41}
  angle: [30.0]
