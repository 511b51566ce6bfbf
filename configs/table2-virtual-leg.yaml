# configs/table2.yaml with the touchdown angle read as the virtual leg's: the angle
# of the hip-contact line at touchdown, phi_c = phi / 2 when the leg lands on its arc
# (Table 1), phi_c = phi when it lands on its toe.  The paper's phi_td may mean
# either; README, "Why the numbers differ", compares the readings.
name: table2-virtual-leg
params: {mass: 1.5, r0: 0.19, EI: 2.7859, g: 9.81}
model: {toe_to_rolling: false, touchdown_angle: virtual_leg, fall_height: 0.05, t_max: 5.0}
solver: {integrator: fast, rtol: 1.0e-10, atol: 1.0e-12}
grid:
  height: {start: 1.0, stop: 2.0, num: 41, scale: r0}
  speed: {start: -10, stop: 10, num: 41, scale: r0}
  angle: {start: -45, stop: 45, num: 37}
