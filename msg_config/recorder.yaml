# Default parameters of the recorder (metro_ato.nodes.recorder); `output` must be set.
/**/recorder:
  ros__parameters:
    output: ""               # MCAP file to write (must not exist)
    chunk_size_bytes: 49152
    use_sim_time: true
