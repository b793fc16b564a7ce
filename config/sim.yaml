# ROS parameters of sim_node (keyed by node name, any namespace). SI units.
# These are also the node's defaults when it starts without a params file (one source of truth);
# `--params-file` / `-p` override them. Meaning of each: docs/interfaces.md ("sim_node") and docs/simulator.md.
/**/sim_node:
  ros__parameters:
    mode: lockstep                # lockstep | real_time
    control_rate: 200.0           # [Hz] control periods per second of sim time (T = 1/control_rate)
    physics_step: 0.001           # [s] RK4 step, shortened to divide the control period
    dof: 4                        # 3 (rigid spin axis) | 4 (magnetic coupling, flywheel a DOF of its own)
    duration: 0.0                 # [s] of sim time; 0 = run until stopped; reached: flush and exit 0
    device_file: gyropto.yaml     # the device file the batch model loads (config/ or a path)
    # Hardware range of the magnetic coupling: commands outside are clamped (and reported).
    coupling_cc_min: 0.0          # [N m s]  PLACEHOLDER (rig coupling range unknown)
    coupling_cc_max: 0.5          # [N m s]  PLACEHOLDER (also the RK4 stability limit at a 1 ms step)
    # coupling_cc_initial: [N m s] applied until the first command; default pto.coupling_cc of device_file
    # initial_ring: [rad] ψ(0); default calibration.initial_ring of device_file
    # initial_ring_speed: [rad/s] ψ̇(0) (flywheel at N ψ̇(0)); default calibration.initial_ring_speed × ω0
    #   of the calibration's harmonic sea (ω0 = π rad/s for T = 2 s)
    command_timeout: 0.25         # [s wall] lockstep wait for each reply (a reply takes < 1 ms; a lost
                                  # best-effort joint_states costs one timeout); 0 = never wait (open loop)
    command_timeouts_before_free_run: 3   # consecutive timeouts, then run on without waiting until a reply
    wave_timeout: 2.0             # [s wall] lockstep wait for the wave stream to cover the next period
    wave_sample_rate: 50.0        # [Hz] the grid of wave/elevation stamps (wave_node's rate)
    max_abs_elevation: 5.0        # [m] |η| above this is absurd: rejected and counted
    max_wave_lead: 60.0           # [s] stamps further ahead of the sim clock are rejected (wall-clock stamps)
    diagnostics_period: 1.0       # [s wall] /diagnostics publication period
    real_time_priority: 0         # real_time mode: SCHED_FIFO priority 1..99 of the process (needs the
                                  # privilege; refused = a warning); 0 = leave the scheduling alone
    # Sensor model of joint_states, per joint: float_pitch, float_yaw, ring, spin_axis, flywheel.
    encoder_counts: [4096, 4096, 4096, 4096, 4096]   # counts per revolution  PLACEHOLDER (0 = ideal)
    position_noise: [0.0, 0.0, 0.0, 0.0, 0.0]        # [rad] σ before quantisation  PLACEHOLDER
    velocity_noise: [0.002, 0.002, 0.01, 0.2, 0.2]   # [rad/s] σ  PLACEHOLDER
    sensor_seed: 0                # seed of the sensor noise (same seed → same measured stream)
