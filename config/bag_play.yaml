# ROS parameters of bag_play (keyed by node name, any namespace). Documented in docs/interfaces.md.
/**/bag_play:
  ros__parameters:
    bag: ""                     # the bag folder (required)
    rate: 1.0                   # time scale of the recorded timing (2.0 = twice as fast)
    as_fast_as_possible: false
    start_offset: 0.0           # s from the bag's start
    topics: ["/*"]              # fnmatch patterns; relative ones resolve in the node's namespace
    remap: [""]                 # ["from:=to", ...]; relative names resolve in the node's namespace
    clock: false                # publish /clock from the bag's stamps
    wait_for_subscribers: 5.0   # s
    delay: 0.25                 # s
    handshake_topic: ""
    handshake_reply: ""
    handshake_timeout: 1.0      # s
    handshake_output: ""
