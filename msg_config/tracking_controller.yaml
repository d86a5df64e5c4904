# Default parameters of tracking_controller (metro_ato.nodes.controller_node): one command per plant step, supervised.
# Generated from metro_ato/nodes/parameters.py by scripts/write_node_docs.py.
/**/tracking_controller:
  ros__parameters:
    controller: atsmc-dob                # atsmc-dob | atsmc | stsmc | pid: tracking controller
    dt_s: 0.01                           # [0.001, 1]: control step [s]
    delay_s: 0.8                         # [0, 10]: nominal transport delay T_d [s]
    lag_s: 0.2                           # (0, 10]: nominal actuator lag tau [s]
    state_timeout_s: 0.3                 # [0, 10]: the safe command once the latest measurement is older than this [s]
    service: false                       # true | false: a line service: track the sections of plan/sections leg by leg, hold the train at every station
    command_readers: ""                  # text: comma-separated nodes whose readers of train/command must be matched (and, for the plant, its writer of train/state) before control/status reports command_readers_matched (the launcher names the plant and the recorder)
    fault_state_drop_rate: 0.0           # [0, 0.99]: fault injection: probability that a train/state message is lost
    fault_state_spike_rate: 0.0          # [0, 0.99]: fault injection: probability per train/state message that a delay spike starts
    fault_state_spike_s: 0.0             # [0, 60]: fault injection: duration of a train/state delay spike [s]
    fault_state_seed: 7                  # [0, 2147483647]: fault injection: seed of the train/state faults
    run_id: ""                           # text: this run's id: messages of another run are ignored and reported ('' = accept any, for a node started by hand)
    use_sim_time: true                   # the plant's /clock
