# The comparison on a second robot: the Franka Emika Panda (scenes/panda.xml, written from its
# published modified D-H parameters, joint ranges and speed limits) runs its end effector back
# and forth on a 36 cm line in front of it (x = 0.5, z = 0.35, y from -0.18 to 0.18 m) while
# its forearm swings between two posts (diameter 9 cm) standing on the plane x = 0.3. Every
# name of the scenario comes from this file: the robot block and the obstacles.
name: panda_compare
robot:
  model: scenes/panda_scene.xml            # relative to this file, the working folder, or shipped
  end_effector: {site: attachment_site}    # the flange
  collision_geoms: auto                    # the colliding geoms of the arm's bodies (13 capsules)
  start: {keyframe: home}
  velocity_limits: [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]   # rad/s, Franka's figures
dt: 0.01
periods: 10
trajectory:
  type: waypoints                          # first leg from the home pose's flange to PA, then PA -> PB -> PA
  points: [[0.5, -0.18, 0.35], [0.5, 0.18, 0.35]]
  leg_time: 1.0
  blend: 0.1
obstacles:
  post_left: {shape: cylinder, pos: [0.3, 0.28, 0.4], radius: 0.045, half_height: 0.4}
  post_right: {shape: cylinder, pos: [0.3, -0.24, 0.4], radius: 0.045, half_height: 0.4}
controllers:
  pinv_midpoint:
    type: pseudoinverse
    criterion: midpoint
    frames: [panda_link4, panda_link3]     # the bodies of joints 4 and 3 (the default)
    obstacles: [post_left, post_right]     # the first two obstacles (the default)
  pinv_obstacle:
    type: pseudoinverse
    criterion: obstacle                    # the report's formulas taken literally (gradient ascent)
  weighted_qp:
    type: weighted_qp                      # tracking, one distance task per post, posture
  hierarchical_qp:
    type: hierarchical_qp                  # [[ee], [avoid_post_left, avoid_post_right], [posture]]
  safety_first_qp:
    type: hierarchical_qp                  # distance inequalities above tracking
    tasks:
      keep_left: {type: obstacle_distance, obstacle: post_left, mode: inequality, min_distance: 0.03}
      keep_right: {type: obstacle_distance, obstacle: post_right, mode: inequality, min_distance: 0.03}
    levels: [[keep_left, keep_right], [ee], [avoid_post_left, avoid_post_right], [posture]]
