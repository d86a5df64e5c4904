# Default parameters of train_plant (metro_ato.nodes.plant_node): the simulated train and /clock, stepped in lockstep or at a rate.
# Generated from metro_ato/nodes/parameters.py by scripts/write_node_docs.py.
/**/train_plant:
  ros__parameters:
    dt_s: 0.01                           # [0.001, 1]: plant step [s]
    delay_s: 0.8                         # [0, 10]: transport delay T_d [s]
    lag_s: 0.2                           # [0, 10]: actuator lag tau [s]
    mass_error_pct: 0.0                  # [-50, 100]: true minus nominal mass [%]
    resistance_error_pct: 0.0            # [-100, 400]: true minus nominal resistance [%]
    speed_noise_std_mps: 0.0             # [0, 10]: speed measurement noise [m/s]
    seed: 1                              # [0, 2147483647]: seed of the noise
    rate: 0.0                            # [0, 1000]: 0: lockstep as fast as possible; r > 0: r x real time
    dwell_s: 2.0                         # [0, 600]: standstill that ends the trip [s]
    max_overrun_s: 60.0                  # [0, 3600]: the trip ends this long after the reference at the latest [s]
    command_timeout_s: 1.0               # [0.001, 600]: lockstep: wall time the plant waits for a command before stepping without it [s]
    watchdog_hold_s: 0.3                 # [0, 10]: the last command is held this long without a fresh one, then the safe brake [s]
    watchdog_brake_mps2: 1.0             # [0.1, 2]: deceleration the watchdog commands [m/s^2]
    departure_readers: ""                # text: comma-separated nodes whose readers of the plant's streams (train/state, /clock) must be matched, on both sides, before the departure (the launcher names the controller and the recorder)
    match_timeout_s: 10.0                # [0, 600]: how long the departure waits for those readers, then goes with a warning [s]
    fault_command_drop_rate: 0.0         # [0, 0.99]: fault injection: probability that a train/command message is lost
    fault_command_spike_rate: 0.0        # [0, 0.99]: fault injection: probability per train/command message that a delay spike starts
    fault_command_spike_s: 0.0           # [0, 60]: fault injection: duration of a train/command delay spike [s]
    fault_command_seed: 8                # [0, 2147483647]: fault injection: seed of the train/command faults
    service: false                       # true | false: a line service: run the legs of plan/journey with the sections of plan/sections, dwell at every station
    dwell_extensions: ""                 # text: service: injected dwell extensions, 'STOP:SECONDS,...' (STOP: the service's departure number, 0 = the first stop)
    random_extension_share: 0.0          # [0, 1]: service: share of the departures whose dwell is extended at random (seeded by `seed`)
    random_extension_max_s: 30.0         # [0, 600]: service: largest random dwell extension [s] (uniform in (0, this])
    replanning: true                     # true | false: service: re-plan a moved departure (event departure-moved) and a train off its plan; in lockstep the departure waits for its re-plan
    replan_threshold_s: 1.0              # [0, 600]: service: a departure this far off its section's plan is moved (event departure-moved) [s]
    replan_wait_s: 30.0                  # [0, 3600]: service, lockstep: wall time a moved departure waits for its re-plan, then goes on the section it has [s]
    run_id: ""                           # text: this run's id: messages of another run are ignored and reported ('' = accept any, for a node started by hand)
