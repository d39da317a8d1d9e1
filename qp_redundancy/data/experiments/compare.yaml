# The main comparison: the report's law (both criterion variants, the report's gains)
# against the weighted and the strictly prioritised QP, on the report's scenario, 10 periods.
name: compare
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
  weighted_qp:
    type: weighted_qp          # tracking, two distance tasks and posture in one QP
  hierarchical_qp:
    type: hierarchical_qp      # [[ee], [avoid_red, avoid_green], [posture]]
  safety_first_qp:
    type: hierarchical_qp      # distance inequalities above tracking
    tasks:
      keep_red: {type: obstacle_distance, obstacle: obstacle_red, mode: inequality, min_distance: 0.03}
      keep_green: {type: obstacle_distance, obstacle: obstacle_green, mode: inequality, min_distance: 0.03}
    levels: [[keep_red, keep_green], [ee], [avoid_red, avoid_green], [posture]]
  mink_ik:
    type: mink_ik              # plain mink.solve_ik: FrameTask, PostureTask, mink's own limits (daqp)
  safe_qp:
    type: safe_qp              # recommended: hard velocity-damper rows that zero velocity always
                               # meets, least-squares tracking under them, clearance ascent and the
                               # clearance-maximising posture in the null space, second-order step
  preview_qp:
    type: preview_qp           # safe_qp guided by a receding-horizon posture plan over the next
                               # 0.5 s of the reference (a QP of 80 variables every 5 ticks)
