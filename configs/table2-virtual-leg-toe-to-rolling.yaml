# configs/table2-virtual-leg.yaml with toe -> rolling re-entry (as in
# configs/table2-toe-to-rolling.yaml): the reading that comes closest to the paper's
# Table 2 (README, "Why the numbers differ").
name: table2-virtual-leg-toe-to-rolling
params: {mass: 1.5, r0: 0.19, EI: 2.7859, g: 9.81}
model: {toe_to_rolling: true, touchdown_angle: virtual_leg, fall_height: 0.05, t_max: 5.0}
solver: {integrator: fast, rtol: 1.0e-10, atol: 1.0e-12}
grid:
  height: {start: 1.0, stop: 2.0, num: 41, scale: r0}
  speed: {start: -10, stop: 10, num: 41, scale: r0}
  angle: {start: -45, stop: 45, num: 37}
