# The full C-Pod's periodic gaits (damping 1 N s/m, hip torque 0.02 N m, the paper's
# leg otherwise) followed along the touchdown angle: fixed points of the apex map
# (height, speed) -> (height', speed'), where the torque's work per stride makes up
# for the damper's loss.  docs/gaits.md discusses them.
name: gaits-cpod-damped
params: {damping: 1.0, hip_torque: 0.02}
gait: {angle: 30.0, guess: [0.404, 0.628]}
family: {parameter: angle, start: 30.0, stop: 40.0, step: 0.5}
