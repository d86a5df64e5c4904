# Default parameters of the line/vehicle data server (metro_ato.nodes.line_server).
# Use: python -m metro_ato.nodes.line_server --ros-args --params-file msg_config/line_data_server.yaml
/**/line_data_server:
  ros__parameters:
    line_file: ""            # project YAML or TTOBench track JSON; "" = the Qingdao interval
    train_file: ""           # project YAML or TTOBench train JSON; "" = the Qingdao train
    from_stop: 0
    to_stop: -1              # -1 = from_stop + 1
    regenerative_braking: true
    use_sim_time: true
