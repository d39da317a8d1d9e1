# Moving cylinders: the red one closes in on the line and the arm's mid-plane from t = 2 s to
# 8 s, the green one sways along y. Every controller reads their current positions (and
# velocities) every tick. The QP controllers carry the hard collision limit (2 cm), the tool for
# obstacles that move; weighted_qp_soft shows what the soft distance tasks alone do.
name: moving_obstacles
scene: scenes/xarm7_obstacles.xml
dt: 0.01
periods: 10
trajectory: {pa: [0.617, -0.2, 0.199], pb: [0.617, 0.2, 0.199], leg_time: 1.0, blend: 0.1}
obstacles:
  obstacle_red:
    motion:
      type: waypoints
      times: [0.0, 2.0, 8.0, 21.0]
      points: [[0.3, 0.2, 0.4], [0.3, 0.2, 0.4], [0.36, 0.16, 0.4], [0.36, 0.16, 0.4]]
  obstacle_green:
    motion:
      type: sinusoid
      axis: [0.0, 1.0, 0.0]
      amplitude: 0.03
      frequency: 0.1
      phase: 0.0
controllers:
  pinv_midpoint: {type: pseudoinverse, criterion: midpoint, k1: 150, k2: 10, k3: 15, kc: 10}
  weighted_qp:
    type: weighted_qp
    collision_limit: {min_distance: 0.02, detection_distance: 0.1}
  hierarchical_qp:
    type: hierarchical_qp
    collision_limit: {min_distance: 0.02, detection_distance: 0.1}
  weighted_qp_soft: {type: weighted_qp}
  safety_first_qp:
    type: hierarchical_qp
    tasks:
      keep_red: {type: obstacle_distance, obstacle: obstacle_red, mode: inequality, min_distance: 0.02}
      keep_green: {type: obstacle_distance, obstacle: obstacle_green, mode: inequality, min_distance: 0.02}
    levels: [[keep_red, keep_green], [ee], [avoid_red, avoid_green], [posture]]
