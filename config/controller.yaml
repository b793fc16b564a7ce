# ROS parameters of controller_node (keyed by node name, any namespace). The pure ControllerConfig
# (gyropto_ros/control/config.py) loads the same file: one source of truth. Units SI; see docs/control.md.
/**/controller_node:
  ros__parameters:
    # --- node shell ---
    autostart: true                  # configure + activate at start-up, so `ros2 run` alone works
    joint_names: [float_pitch, float_yaw, ring, spin_axis, flywheel]  # the rig's names, contract order
    command_output: float64          # float64 (std_msgs/Float64) | float64_multi_array (ros2_control)
    command_topic: ""                # "" = coupling/cc_command; e.g. /coupling_controller/commands
    safe_ack_timeout: 3.5            # [s] on deactivate/exit: wait this long for the safe c_c to be acknowledged
                                     #     (0.1 s with config/fastdds_profiles.xml, up to 3 s without: docs/rig.md)
    cc_applied_joint: coupling       # joint_states entry whose effort is the applied c_c; "" = the rig never reports it
    plan_device_file: ""             # the predictive mode's model of the device, e.g. gyropto.yaml (its Jp, c_g: the
                                     # ones below); "" = none: the node starts ~1 s faster and the law runs alone
    stamp_source: header             # header | arrival: judge stamps from header.stamp, or stamp on arrival
    # --- coupling range and defaults [N m s] ---
    coupling_cc_min: 0.005           # PLACEHOLDER hardware range of the magnetic coupling
    coupling_cc_max: 0.2             # PLACEHOLDER
    coupling_cc_safe: 0.052          # seed value: the passive device keeps sync with it
    coupling_cc_nominal: 0.013       # the law's c_c at the reference speed (tuned, docs/control.md)
    coupling_cc_rate_max: 0.05       # [N m s / s] PLACEHOLDER slew limit of the coupling driver
    # --- semi-active law (docs/control.md) ---
    law_reference_speed: 70.8        # [rad/s] spin-axis speed N·ω of the design sea (seed: 22.54 × π)
    law_speed_exponent: 3.0          # nominal scales as (synchronous speed / reference) ** exponent
    law_speed_scale_max: 1.5         # cap of that scale (no run-away when the ring locks above ω0)
    law_deficit_gain: -5.0           # c_c change per unit relative speed deficit, in units of nominal
    law_deviation_gain: 0.0          # c_c change per unit |speed deficit|, in units of nominal
    law_slip_gain: 0.0               # c_c change per unit slip-ratio excess, in units of nominal
    law_fast_time: 0.5               # [s] low-pass of |θ̇| (removes the 2ω ripple)
    law_slow_time: 20.0              # [s] synchronous reference speed
    law_deadband: 0.002              # [N m s] play (hysteresis) half-width
    law_min_speed: 10.0              # [rad/s] below this flywheel speed: safe c_c
    law_slip_std_max: 1.0            # [rad/s] the law acts only on estimates this good
    law_margin_reference: 26.0       # [s] PLACEHOLDER lock margin Jp·Φ/ĉ_g at which the margin factor is 1 (tuned on the
                                     #     placeholder Jp, c_g: median 23 s on the tuning seas; re-measure on a rig)
    law_margin_exponent: 2.0         # nominal also scales as (lock margin / reference) ** exponent (0 = off)
    law_tilt_time: 10.0              # [s] time constant of the float-tilt statistics
    law_identify_window: 2.0         # [s] online identification of Jp and c_g for the lock margin; 0 = off
    law_identify_memory: 120.0       # [s] its forgetting time constant (and the float inertia's, below)
    law_identify_min_time: 20.0      # [s] of data before the identified Jp/c_g (and float inertia) is used
    law_identify_rate_span: 2        # samples each side of the identifications' rates; a longer central difference
                                     #     reads the driver's gain better with noisy encoders and costs the control
    law_identify_rate_method: central  # central differences | quartic (a Savitzky-Golay slope over the span)
    law_identify_float_window: 1.0   # [s] online identification of the float's inertia for the predictive mode's
                                     #     model (needs the wave preview); 0 = off (the device file's float)
    law_identify_float_fit: reader_driver_strong  # inertia (J1 alone), and reader_driver while the warning
                                     #     holds with the gain read above 1; the other choices:
                                     #     inertia | joint (J1 and the gyroscopic moment's Jp) | joint_driver
                                     #     | joint_driver_warned (joint_driver while the driver-gain warning holds)
                                     #     | reader (the J1 of the driver-gain reader's joint fit)
                                     #     | reader_driver (that J1 and the reader's driver gain in the model)
                                     #     | reader_driver_warned (reader_driver while the warning holds)
    law_driver_gain_tolerance: 0.15  # PLACEHOLDER warn when the driver's gain estimate is off 1 by more; 0 = never.
                                     #     The batch twin's: no sound driver beyond 0.075, every 20 % one beyond
                                     #     0.15 (docs/rig.md §6); set it from the rig's own scatter
    law_driver_gain_span: 12         # the driver's gain read by a second identification pair, quartic slopes over
                                     #     this many samples each side (the control's pair untouched); 0 = that pair
    law_plan_every: 4.0              # [s] predictive mode (needs wave/elevation ≥ horizon + 2.1 s ahead): a choice of
                                     #     c_c this often; 0 = off. 4 s with the horizon below: docs/control.md §2
    law_plan_horizon: 16.0           # [s] how far ahead the device model runs per candidate c_c
    law_plan_slack: 0.3              # take the most energy among candidates within this of the best in-band share
    law_plan_ensemble_spread: 0.0    # score each candidate over J1 × (1 ∓ this) as well (a mean); 0 = J1 alone
    law_plan_peak_frequency: 0.0     # [rad/s] ω0 of the band it holds; 0 = the wave preview's periodogram peak
    law_plan_delay: 0.25             # [s] a choice takes effect this long after the measurement it is made from
                                     #     (its evaluation: ~0.1 s on a worker thread beside the measurements)
    law_utilisation_gain: 0.0        # [1/s] lock-utilisation factor: d ln(factor)/dt = gain · (reference − peak); 0 = off
    law_utilisation_proportional: 0.0  # lock-utilisation factor also × exp(this · (reference − utilisation)); 0 = off
    law_utilisation_reference: 0.85  # share of the ring's drive capacity aimed at (the lock breaks at 1)
    law_utilisation_time: 4.0        # [s] averaging of the float motion demodulated by the ring
    law_utilisation_release: 20.0    # [s] release time of the utilisation peak tracker
    law_utilisation_factor_min: 0.25 # bounds of the factor
    law_utilisation_factor_max: 4.0
    # --- watchdog and time [s] ---
    watchdog_timeout: 0.1            # stale after this long without a measurement
    time_jump_forward: 1.0           # a forward gap beyond this re-initialises the estimator
    clock_step_tolerance: 0.25       # stamps advancing this much more than their arrival: the driver's clock stepped
    # --- encoder consistency (docs/control.md, "Faults") ---
    max_acceleration: 5000.0         # [rad/s²] PLACEHOLDER a sample implying more (after the last good ones): outlier
    outlier_counts: 8                # [counts] ... and departing by more than this (quantisation at high rates)
    fault_outliers: 3                # outliers of one encoder within fault_window samples: encoder fault, safe c_c
    fault_window: 50                 # [samples]
    fault_recovery_samples: 100      # consecutive consistent samples that end a fault
    recovery_sigma: 6.0              # [σ] consistent = no outlier and a flywheel innovation below this
    fault_recovery_counts: 16        # [counts] ... and each faulty encoder turned by more than this meanwhile
    adaptation_window: 20            # [samples] time constant of the spin-axis process-noise adaptation
    # --- estimator: encoders ---
    counts_per_rev: 4096.0           # PLACEHOLDER encoder resolution (spin axis, flywheel)
    encoder_noise: 1.0e-4            # [rad] PLACEHOLDER noise on top of quantisation
    # --- estimator: rig model (the controller's own numbers, never the simulator's code) ---
    inertia_flywheel_polar: 0.10     # Jp [kg m²] PLACEHOLDER
    generator_cg: 8.0e-4             # c_g [N m s] PLACEHOLDER (the seed calibration, docs/model.md §9)
    spin_axis_jerk_density: 100.0   # [rad²/s⁵] PLACEHOLDER process noise (tuned, docs/control.md)
    flywheel_accel_density: 0.03     # [rad²/s³] PLACEHOLDER process noise (gyroscopic u̇ term)
    initial_speed_std: 100.0         # [rad/s] prior at (re)initialisation
    initial_accel_std: 100.0         # [rad/s²] prior at (re)initialisation
