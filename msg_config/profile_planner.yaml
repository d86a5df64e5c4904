# Default parameters of the profile planner (metro_ato.nodes.planner_node).
/**/profile_planner:
  ros__parameters:
    method: rr-abc           # rr-abc | abc | ga | cruise | optimal
    trip_time_s: 147.0
    seed: 1
    budget: 0                # 0 = the method's default evaluation budget
    speed_limit: safety      # safety | line
    use_sim_time: true
