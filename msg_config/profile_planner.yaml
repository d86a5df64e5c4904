# Default parameters of profile_planner (metro_ato.nodes.planner_node): the reference profile, planned in a worker thread.
# Generated from metro_ato/nodes/parameters.py by scripts/write_node_docs.py.
/**/profile_planner:
  ros__parameters:
    method: rr-abc                       # rr-abc | abc | ga | cruise | optimal: planning method
    trip_time_s: 147.0                   # [1, 100000]: planned running time of the interval [s]
    seed: 1                              # [1, 2147483647]: seed of the planner's random generator
    budget: 0                            # [0, 10000000]: fitness evaluations (0: the method's default)
    objective: traction                  # traction | net: what the plan minimises: the traction work at the wheel (the paper's) or the net electrical energy
    speed_limit: safety                  # safety | line: limit to plan under
    traction_share: 1.0                  # [0.5, 1]: share of the traction envelope the plan may use (tracking headroom)
    braking_share: 0.9                   # [0.5, 1]: share of the braking envelope the plan may use (tracking headroom)
    speed_margin_mps: 0.2                # [0, 5]: the plan stays this far under the speed limit [m/s]
    run_id: ""                           # text: this run's id: messages of another run are ignored and reported ('' = accept any, for a node started by hand)
    use_sim_time: true                   # the plant's /clock
