# recorder parameters (spas_control/nodes/recorder.py): every topic of the run as raw CDR into a
# rosbag2 bag (MCAP, version 9) with simulated-time timestamps.
#   recorder --ros-args --params-file <this file> -p output_dir:=runs/<run>/bag
#
# output_dir: the bag directory to create (must not exist; parents are created). Empty:
#   rosbag2_<YYYY_MM_DD-HH_MM_SS> in the working directory, as `ros2 bag record`.
# topics: absolute names; "all" = every topic of spas_msgs_py.topics.topic_table(arms) (/clock,
#   /diagnostics, /estop, /fulcrum/*, every /armN/... and the /sim ground truth).
# arms: arm count, for "all".
# mode: lockstep (every subscription reliable: nothing is dropped) or realtime (sensor streams
#   best effort, as they are published). Same value as the bridge's.
# queue_depth: history depth of every subscription (deeper than the contract's, so a recorder
#   that falls behind for a moment loses nothing; QoS matching does not depend on depth).
# scenario_file: the launcher's <run_dir>/scenario.yaml, copied into the bag as scenario.yaml
#   and stored in metadata.yaml (custom_data spas.scenario) for spas-analyze. Empty: none.
/recorder:
  ros__parameters:
    output_dir: ""
    topics: ["all"]
    arms: 2
    mode: lockstep
    queue_depth: 1000
    scenario_file: ""
