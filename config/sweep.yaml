# gyropto sweep: the operating envelope over a sea-state scatter (docs/envelope.md). SI units.
# Loaded and validated by gyropto_ros.jobs.sweep_cell.load_sweep_config.

scatter: scatter_north_atlantic.yaml   # the site's Hs-Tz scatter, in config/ (itself a PLACEHOLDER)
froude_scale: 25.0      # lambda: full-scale length / model length  PLACEHOLDER (docs/envelope.md, "Scaling")
gamma: 3.3              # JONSWAP peak enhancement of every sea of the sweep (the project's lab seas)
seawater_density: 1025.0   # [kg/m^3] full-scale water, for the full-scale power (the model floats in fresh water)

# Strategies: the semi-active law (config/controller.yaml), these fixed couplings, and the hindsight best
# constant per sea (best of this set, refined by a 1-D search between its neighbours).
fixed_cc: [0.005, 0.01, 0.015, 0.02, 0.03, 0.052]   # [N m s]; 0.005 = the coupling's lower limit, 0.052 the seed's
hindsight_evaluations: 4    # extra fixed runs of the golden-section refinement (0 = best of the set only)
skip: 10.0                  # [s] metrics start after one sync window (as gyropto evaluate)
ramp: 10.0                  # [s] cosine ramp of the seas

# Grids: the scatter's bins within hs_range x tz_range (full scale), merged merge x merge; seeds per sea;
# seconds of sim time per run. Command-line options override these.
presets:
  small:        # a few minutes on 2 cores: 5 x 5 cells of 2 m x 2 s, one seed, 200 s runs
    hs_range: [0.0, 10.0]     # [m] full scale
    tz_range: [4.0, 14.0]     # [s] full scale
    merge: 2
    seeds: [31]
    duration: 200.0
  full:         # 10 x 10 cells of 1 m x 1 s (99.2 % of the scatter's occurrence), three seeds, 600 s runs
    hs_range: [0.0, 10.0]
    tz_range: [4.0, 14.0]
    merge: 1
    seeds: [31, 32, 33]
    duration: 600.0
