# The reference report's law with its chosen gains, both criterion variants, 10 periods.
name: seed_pinv
scene: scenes/xarm7_obstacles.xml
dt: 0.01
periods: 10
trajectory:
  pa: [0.617, -0.2, 0.199]
  pb: [0.617, 0.2, 0.199]
  leg_time: 1.0
  blend: 0.1
controllers:
  pinv_midpoint:
    type: pseudoinverse
    criterion: midpoint
    k1: 150
    k2: 10
    k3: 15
    kc: 10
  pinv_obstacle:
    type: pseudoinverse
    criterion: obstacle
    k1: 150
    k2: 10
    k3: 15
    kc: 10
