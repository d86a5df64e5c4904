# Default parameters of recorder (metro_ato.nodes.recorder): a rosbag2-style MCAP file of every contract topic.
# Generated from metro_ato/nodes/parameters.py by scripts/write_node_docs.py.
/**/recorder:
  ros__parameters:
    output: ""                           # text: MCAP file to write (must not exist)
    chunk_size_bytes: 49152              # [1024, 1073741824]: MCAP chunk size: at most one chunk is lost on SIGKILL
    run_id: ""                           # text: this run's id: messages of another run are ignored and reported ('' = accept any, for a node started by hand)
    use_sim_time: true                   # the plant's /clock
