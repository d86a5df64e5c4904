# Monte Carlo robustness: 1,000 closed-loop runs, 250 seeded draws of the train (delay, lag,
# mass and resistance error, speed noise, gusts, noise seed) for each of the four
# controllers. Every controller meets the same 250 trains (common random numbers).
# The 147 s RR-ABC profile of the Qingdao interval, planned once, is the reference.
#   python -m metro_ato sweep msg_config/sweeps/robustness_mc.yaml --out out/robustness
#   python -m metro_ato sweep-report out/robustness
study: robustness_mc
description: KPI distributions of the four controllers over 250 random trains each
run: track
fixed:
  trip_time_s: 147
grid:
  controller: [atsmc-dob, atsmc, stsmc, pid]
random:
  count: 250
  seed: 2020
  draws:
    delay_s: {uniform: [0.3, 1.2]}
    lag_s: {uniform: [0.05, 0.4]}
    mass_error_pct: {normal: [0, 4], clip: [-10, 10]}
    resistance_error_pct: {normal: [0, 10], clip: [-30, 30]}
    noise_std_mps: {uniform: [0.0, 0.05]}
    disturbance_std_mps2: {uniform: [0.0, 0.02]}
    seed: {integers: [0, 1000000000]}
