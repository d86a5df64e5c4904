# Default parameters of line_data_server (metro_ato.nodes.line_server): the line, the train and the safety limits, latched.
# Generated from metro_ato/nodes/parameters.py by scripts/write_node_docs.py.
/**/line_data_server:
  ros__parameters:
    line_file: ""                        # text: bundled line name or line file (project YAML, TTOBench track JSON); '' = qingdao
    train_file: ""                       # text: bundled train name or train file; '' = qingdao
    from_stop: 0                         # [0, 100000]: index of the departure stop
    to_stop: -1                          # [-1, 100000]: index of the arrival stop; -1: from_stop + 1
    regenerative_braking: true           # true | false: TTOBench trains: include the regenerative brake
    receptivity: -1.0                    # float: share of the regenerated energy the supply absorbs, in [0, 1]; -1: the train file's
    auxiliary_power_kw: -1.0             # float: auxiliary power (HVAC, lighting) [kW] >= 0; -1: the train file's
    whole_line: false                    # true | false: serve the whole line with all its stations (a line service) instead of the interval from_stop..to_stop
    run_id: ""                           # text: this run's id: messages of another run are ignored and reported ('' = accept any, for a node started by hand)
    use_sim_time: true                   # the plant's /clock
