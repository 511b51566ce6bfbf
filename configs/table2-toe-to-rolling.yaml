# configs/table2.yaml with one change to the model: toe stance switches back to
# rolling stance when the leg's arc would pass below the ground (toe_to_rolling), a
# transition the paper does not name.  Same domain, leg and grid.
name: table2-toe-to-rolling
params: {mass: 1.5, r0: 0.19, EI: 2.7859, g: 9.81}
model: {toe_to_rolling: true, fall_height: 0.05, t_max: 5.0}
solver: {integrator: fast, rtol: 1.0e-10, atol: 1.0e-12}
grid:
  height: {start: 1.0, stop: 2.0, num: 41, scale: r0}
  speed: {start: -10, stop: 10, num: 41, scale: r0}
  angle: {start: -45, stop: 45, num: 37}
