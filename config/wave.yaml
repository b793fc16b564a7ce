# ROS parameters of wave_node (keyed by node name, any namespace). Documented in docs/interfaces.md.
/**/wave_node:
  ros__parameters:
    clock: sim                  # sim: follow the simulator's /clock (lockstep and real time) | wall: no simulator
    preset: jonswap_default     # a name of config/sea_states.yaml
    seed: -1                    # overrides a spectral preset's seed; -1 = the preset's own
    sample_rate: 50.0           # Hz; stamps k / sample_rate in integer ns
    preview_horizon: 8.0        # s: every sample with stamp <= clock + preview_horizon is published
    history: 0.0                # s of past published at a (re)start
    start_time: 0.0             # s: sea time of the first sample (the stream before any /clock)
    record_csv: ""              # a measured (t [s], eta [m]) CSV instead of the preset; "" = none
    record_method: cubic        # cubic | linear: interpolation of the record (docs/waves.md)
    frame_id: float_reference
    wait_for_subscribers: 1     # the stream starts once this many wave/elevation subscriptions matched
    wait_for_node: sim_node     # ... one of them by this node ("" = any): a recorder started first must not take the start
    wall_clock_period: 0.02     # s: publishing tick with clock: wall
    diagnostics_period: 1.0     # s of wall time
