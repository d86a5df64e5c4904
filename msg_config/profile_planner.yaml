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
    cell_traction_share: true            # true | false: single trips: plan for tracking, as track --trip-time does: at most the train's cell-consistent traction share (every planning cell inside the envelope) and the comfort headroom (average jerk), as far as the trip time allows
    braking_share: 0.9                   # [0.5, 1]: share of the braking envelope the plan may use (tracking headroom)
    speed_margin_mps: 0.2                # [0, 5]: the plan stays this far under the speed limit [m/s]
    service: false                       # true | false: a line service: plan the journey over stops from_stop..to_stop (or journey_file), publish plan/journey and plan/sections, re-plan on the train's events
    from_stop: 0                         # [0, 100000]: service: first stop of the journey (track index)
    to_stop: -1                          # [-1, 100000]: service: last stop of the journey; -1: the last of the track
    station_dwell_s: 30.0                # [0, 600]: service: least dwell at every intermediate stop [s]
    supplement_pct: 8.0                  # [0, 200]: service: running-time supplement over the fastest run [%]
    journey_file: ""                     # text: service: a journey id or file (its timing points; '' = a plain timetable from the stops)
    round_trip: false                    # true | false: service: turn round at the terminus and run back
    trips: 1                             # [1, 50]: service: round trips with round_trip (1 without)
    layover_s: 120.0                     # [0, 3600]: service: layover at a terminus before the next journey [s]
    replanning: true                     # true | false: service: re-plan a moved departure (event departure-moved) and a train off its plan; in lockstep the departure waits for its re-plan
    run_id: ""                           # text: this run's id: messages of another run are ignored and reported ('' = accept any, for a node started by hand)
    use_sim_time: true                   # the plant's /clock
