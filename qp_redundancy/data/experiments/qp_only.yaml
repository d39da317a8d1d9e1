# The two QP controllers of the comparison, on the report's scenario (the base of the QP sweeps).
name: qp_only
scene: scenes/xarm7_obstacles.xml
dt: 0.01
periods: 10
trajectory: {pa: [0.617, -0.2, 0.199], pb: [0.617, 0.2, 0.199], leg_time: 1.0, blend: 0.1}
controllers:
  weighted_qp:
    type: weighted_qp
  hierarchical_qp:
    type: hierarchical_qp
