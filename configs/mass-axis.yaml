# A model parameter as a grid axis: the Table 2 domain for three body masses (any
# params key can be an axis; scale: r0 then uses each grid point's r0).
name: mass-axis
params: {r0: 0.19, EI: 2.7859, g: 9.81}
grid:
  height: {start: 1.0, stop: 2.0, num: 21, scale: r0}
  speed: {start: -10, stop: 10, num: 21, scale: r0}
  angle: {start: -45, stop: 45, num: 19}
  mass: [1.0, 1.5, 3.0]
