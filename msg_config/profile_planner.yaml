# Default parameters of the profile planner (metro_ato.nodes.planner_node).
/**/profile_planner:
  ros__parameters:
    method: rr-abc           # rr-abc | abc | ga | cruise | optimal
    trip_time_s: 147.0
    seed: 1
    budget: 0                # 0 = the method's default evaluation budget
    speed_limit: safety      # safety | line
    traction_share: 1.0      # tracking headroom: shares of the envelopes the plan may use
    braking_share: 0.9
    speed_margin_mps: 0.2    # and the margin under the speed limit
    use_sim_time: true
