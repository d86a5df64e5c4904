# Energy against trip time on every section of a bundled metro line: the Beijing Subway
# train (TTOBench) on the 13 stop-to-stop sections of Songjiazhuang -> Yizhuang, each planned
# for 1.05 to 1.5 times its own minimum running time, with RR-ABC and the exact optimum.
#   python -m metro_ato sweep msg_config/sweeps/energy_vs_trip_time.yaml --out out/energy
#   python -m metro_ato sweep-report out/energy
study: energy_vs_trip_time
description: planned traction energy over trip time, per section and method
run: plan
fixed:
  line: ttobench:CN_Songjiazhuang_Yizhuang
  train: ttobench:CN_Beijing_Subway
  direction: up
  plan_seed: 1
grid:
  section: all
  method: [rr-abc, optimal]
  trip_time_factor: [1.05, 1.1, 1.2, 1.3, 1.4, 1.5]
