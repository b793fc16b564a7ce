# ROS parameters of bag_record (keyed by node name, any namespace). Documented in docs/interfaces.md.
/**/bag_record:
  ros__parameters:
    output: ""                  # bag folder; "" = gyropto_<UTC time>; an existing folder is refused
    topics: ["*", /diagnostics, /clock]   # fnmatch patterns; relative ones resolve in the node's namespace
    discovery_period: 0.1       # s: how often the graph is searched for new matching topics
    diagnostics_period: 1.0     # s of wall time
