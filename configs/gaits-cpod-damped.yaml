# The full C-Pod's periodic gaits (damping 1 N s/m, hip torque 0.02 N m, the paper's
# leg otherwise) followed along the touchdown angle: fixed points of the apex map
# (height, speed) -> (height', speed'), with toe -> rolling re-entry.  Their ledger:
# the rolling stance's own energy error, not the torque, makes up for the damper's
# loss (docs/gaits.md).
name: gaits-cpod-damped
model: {kind: cpod, toe_to_rolling: true}
params: {damping: 1.0, hip_torque: 0.02}
gait: {angle: 30.0, guess: [0.404, 0.628]}
family: {parameter: angle, start: 30.0, stop: 40.0, step: 0.5}
