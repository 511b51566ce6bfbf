# A small grid over the Table 2 domain that runs in a few seconds: for trying things
# out and for CI (make reproduce-quick).
name: quick
grid:
  height: {start: 1.0, stop: 2.0, num: 9, scale: r0}
  speed: {start: -10, stop: 10, num: 9, scale: r0}
  angle: {start: -45, stop: 45, num: 13}
