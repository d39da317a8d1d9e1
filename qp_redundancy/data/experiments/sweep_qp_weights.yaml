# The QP obstacle-distance tasks: their weight (cost, against the tracking cost of 1) and their
# activation distance, on both QP controllers (both cylinders' tasks change together).
name: sweep_qp_weights
base: qp_only.yaml
set:
  periods: 5
studies:
  cost_activation:
    grid:
      controllers.*.tasks.avoid_{red,green}.cost: [0.05, 0.1, 0.2, 0.5]
      controllers.*.tasks.avoid_{red,green}.activation_distance: [0.08, 0.09, 0.1, 0.12]
