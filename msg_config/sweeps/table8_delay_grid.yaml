# Table 8-like: ATSMC+DOB and the three other controllers over a grid of transport delays
# T_d and lags tau (the paper's four pairs are on the diagonal), tracking the planner's
# 153 s RR-ABC profile of the Qingdao interval (planned once, shared by every point).
#   python -m metro_ato sweep msg_config/sweeps/table8_delay_grid.yaml --out out/table8
#   python -m metro_ato sweep-report out/table8
study: table8_delay_grid
description: stop error and speed error over T_d x tau, per controller (paper Table 8)
run: track
fixed:
  line: qingdao
  train: qingdao
  trip_time_s: 153
  method: rr-abc
  plan_seed: 1
grid:
  controller: [atsmc-dob, atsmc, stsmc, pid]
  delay_s: [0.5, 0.8, 1.0, 1.2]
  lag_s: [0.1, 0.2, 0.3, 0.4]
