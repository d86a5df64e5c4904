# Default parameters of the tracking controller (metro_ato.nodes.controller_node).
/**/tracking_controller:
  ros__parameters:
    controller: atsmc-dob    # atsmc-dob | atsmc | stsmc | pid
    dt_s: 0.01
    delay_s: 0.8             # nominal transport delay T_d the controller compensates
    lag_s: 0.2               # nominal actuator lag tau
    command_readers: ""     # nodes that must read train/command before control/status says
                             # command_readers_matched (the launcher: train_plant,recorder)
    use_sim_time: true
