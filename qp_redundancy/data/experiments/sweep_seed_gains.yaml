# The reference report's three gain studies, repeated for both criterion variants of the
# original law (each point runs every controller of the base: pinv_midpoint, pinv_obstacle).
# The other gains stay at the report's choice (K1 = 150, Kc = 10, K2 = 10, K3 = 15).
name: sweep_seed_gains
base: seed_pinv.yaml
set:
  periods: 10
studies:
  k1:
    grid:
      controllers.*.k1: [10, 50, 100, 150, 200]
  kc:
    grid:
      controllers.*.kc: [2, 5, 10, 20]
  k2_k3:
    zip:
      controllers.*.k2: [5, 10, 15, 15, 20]
      controllers.*.k3: [10, 15, 15, 20, 25]
