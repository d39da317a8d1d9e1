# Random scenes the comparison was not tuned on: both cylinders moved and resized, the line
# moved, legs from 0.5 to 1.5 s; every controller of compare.yaml, 3 periods each.
# Run with `qp-redundancy benchmark benchmark_random` (see the README for its table).
name: benchmark_random
base: compare.yaml
seed: 7
scenes: 200
set: {periods: 3}
sample:
  trajectory.leg_time: {uniform: [0.5, 1.5]}
  obstacles.obstacle_red.pos: {uniform: [[0.25, 0.12, 0.4], [0.40, 0.30, 0.4]]}
  obstacles.obstacle_red.radius: {uniform: [0.03, 0.07]}
  obstacles.obstacle_green.pos: {uniform: [[0.25, -0.30, 0.4], [0.40, -0.12, 0.4]]}
  obstacles.obstacle_green.radius: {uniform: [0.03, 0.07]}
  trajectory.pa: {uniform: [[0.55, -0.30, 0.15], [0.65, -0.15, 0.30]]}
  trajectory.pb: {uniform: [[0.55, 0.15, 0.15], [0.65, 0.30, 0.30]]}
reject: [start_collision]
feasibility: true
