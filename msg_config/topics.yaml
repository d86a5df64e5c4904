# metro_ato topic contract, version 1.
#
# Names without a leading slash are relative: a graph started in namespace /train1 uses
# /train1/train/state; /clock is global. Types are std_msgs (plus rosgraph_msgs/Clock).
# Every Float64MultiArray is a table: layout.dim[0] = rows (label "rows@<run id>", size n,
# stride n*k), layout.dim[1] = columns (label = the field names joined by ",", size k,
# stride k), data_offset 0, data row-major. `fields` below lists the columns, with units in the
# names. String payloads are YAML (documents, first line "# run_id: <run id>") or JSON
# (status, events, departure: key "run_id"). The run id (16 hex digits, one per run) keeps a
# node from acting on another run's messages (metro_ato/nodes/identity.py). `subscribers` are the
# nodes that subscribe in the default graph. /clock drives every node but the plant (which
# publishes it); in one process the nodes share one /clock subscription: the launcher's, or
# the recorder's (run_ato.py: then the launcher reads no /clock).
version: 1
qos:
  latched: {reliability: reliable, durability: transient_local, history: keep_last, depth: 1}
  # Status topics keep their history for late joiners (the recorder too): a quick succession
  # of states (waiting, planning, ready) must not overwrite one another before delivery.
  status: {reliability: reliable, durability: transient_local, history: keep_last, depth: 100}
  # Streams keep the last 5000 samples, not all: a reliable KEEP_ALL writer blocks, then fails
  # to publish, once a reader that died (SIGKILL) leaves its queue unacknowledged, until DDS
  # drops the dead reader (its lease, ~20 s); measured in tests/nodes/test_faults.py. 5000 (50 s of 100 Hz)
  # so that a live recorder in its own process on a loaded machine is never that far behind
  # (docs/NODES.md, QoS; BENCHMARKS.md has the measured losses); no slower than 1000.
  stream: {reliability: reliable, durability: volatile, history: keep_last, depth: 5000}
  clock: {reliability: reliable, durability: volatile, history: keep_last, depth: 5000}
topics:
  line/description:
    type: std_msgs/msg/String
    qos: latched
    publisher: line_data_server
    subscribers: [profile_planner, tracking_controller, train_plant, recorder]
    payload: "YAML line document (format metro_ato.line/1, SI units) of the interval"
  line/vehicle:
    type: std_msgs/msg/String
    qos: latched
    publisher: line_data_server
    subscribers: [profile_planner, tracking_controller, train_plant, recorder]
    payload: "YAML train document (format metro_ato.train/1, SI units)"
  line/safety_limit:
    type: std_msgs/msg/Float64MultiArray
    qos: latched
    publisher: line_data_server
    subscribers: [recorder]
    fields: [s_m, fixed_mps, ebi_mps, safety_mps]
  plan/request:
    type: std_msgs/msg/Float64
    qos: stream
    publisher: external
    subscribers: [profile_planner, recorder]
    payload: "requested trip time [s]; replaces the planner's trip_time_s parameter"
  plan/progress:
    type: std_msgs/msg/Float64MultiArray
    qos: stream
    publisher: profile_planner
    subscribers: [recorder]
    fields: [iteration, evaluations, best_fitness, wall_time_s]
  plan/status:
    type: std_msgs/msg/String
    qos: status
    publisher: profile_planner
    subscribers: [launcher, train_plant, recorder]
    payload: 'JSON {"state": waiting|planning|ready|failed|replanning|replanned|replan-failed, "message", "method", "trip_time_s", ...; a re-plan adds "revision", "leg", "reason", "latency_s", "cpu_s", "terminus_arrival_s"}'
  plan/profile:
    type: std_msgs/msg/Float64MultiArray
    qos: latched
    publisher: profile_planner
    subscribers: [tracking_controller, train_plant, recorder]
    fields: [t_s, s_m, v_mps, a_mps2, mode]
  plan/journey:
    type: std_msgs/msg/Float64MultiArray
    qos: latched
    publisher: profile_planner
    subscribers: [train_plant, recorder]
    fields: [leg, journey, direction, start_m, end_m, departure_s, arrival_s, min_dwell_s]
    payload: "a line service's timetable, one row per leg over the whole service (service time from the first departure; direction 0 up, 1 down the track; positions along that direction's line)"
  plan/sections:
    type: std_msgs/msg/Float64MultiArray
    qos: status
    publisher: profile_planner
    subscribers: [tracking_controller, train_plant, recorder]
    fields: [revision, leg, direction, departure_s, energy_j, t_s, s_m, v_mps, a_mps2, mode]
    payload: "a line service's section profiles, the rows of one or more legs of one plan revision (0: the timetable; each re-plan raises it): t_s from the leg's departure, departure_s its planned departure (service time), energy_j its planned traction energy; the highest revision of a leg wins"
  train/depart:
    type: std_msgs/msg/String
    qos: latched
    publisher: launcher
    subscribers: [train_plant, recorder]
    payload: 'JSON {"trip": n}: the train may leave the platform once it has a profile'
  train/state:
    type: std_msgs/msg/Float64MultiArray
    qos: stream
    publisher: train_plant
    subscribers: [tracking_controller, recorder]
    fields: [step, t_s, s_m, v_mps, a_mps2, traction_n, braking_n, actuator_mps2, s_measured_m,
             v_measured_mps, emergency]
    payload: "emergency: 0 the controller drives, 1 the watchdog brake holds the train, 2 the ATP emergency brake"
  train/command:
    type: std_msgs/msg/Float64MultiArray
    qos: stream
    publisher: tracking_controller
    subscribers: [train_plant, recorder]
    fields: [step, t_s, a_cmd_mps2, s_ref_m, v_ref_mps, status]
    payload: "status: 0 ok, 1 saturated, 2 invalid input (safe brake), 3 holding at the platform, 4 stale measurement (safe brake), 5 profile not of this line (safe brake)"
  control/status:
    type: std_msgs/msg/String
    qos: status
    publisher: tracking_controller
    subscribers: [train_plant, recorder]
    payload: 'JSON {"controller", "dt_s", "delay_s", "lag_s", "state": waiting|ready, "message", "command_readers_matched": true once train/command reaches every command_readers node}'
  train/status:
    type: std_msgs/msg/String
    qos: status
    publisher: train_plant
    subscribers: [launcher, recorder]
    payload: 'JSON {"state": waiting|running|arrived|stopped, "t_s", "s_m", "message"}'
  recorder/status:
    type: std_msgs/msg/String
    qos: status
    publisher: recorder
    subscribers: [train_plant]
    payload: 'JSON {"state": "recording", "writers_matched": the volatile topics whose writers (the graph nodes publishing them) the recorder''s readers have matched, sorted}; not itself recorded'
  train/events:
    type: std_msgs/msg/String
    qos: stream
    publisher: train_plant
    subscribers: [launcher, profile_planner, recorder]
    payload: 'JSON {"event": controller-silent|watchdog-brake|commands-resumed|atp-emergency-brake|readers-missing|foreign-messages|doors-closed|departure|arrival|doors-open|dwell-extended|departure-moved|replan-missed|waiting-for-section, "message", "step", "t_s", "s_m", "v_mps"; a line service adds "leg", "stop", "deviation_s", "timetable_s", "time_s" (service time), "departure_s", "planned_s", "stop_error_m", "extension_s" as the event has them}'
  control/events:
    type: std_msgs/msg/String
    qos: stream
    publisher: tracking_controller
    subscribers: [launcher, profile_planner, recorder]
    payload: 'JSON {"event": stale-state|state-fresh|reference-recovered|recovery-refused|profile-rejected|foreign-messages|section-switched, "message", "step", "t_s"; a line service adds "leg", "s_m", "v_mps"}'
  /clock:
    type: rosgraph_msgs/msg/Clock
    qos: clock
    publisher: train_plant
    subscribers: [recorder, launcher]
    payload: "simulated time, one message per plant step"
