# GyroPTO device: a reduced-scale placeholder set (docs/model.md §10). SI units.
# Values marked PLACEHOLDER stand in for the unknown rig values (documented engineering choices);
# replace them with measured ones. Loaded and validated by gyropto_ros.model.load_device.

float:
  diameter: 0.5                 # d [m]  PLACEHOLDER: sphere, half submerged
  cylinder_height: 0.0          # c [m]  PLACEHOLDER: cylinder between the hemispheres (0 = sphere)
  lever_length: 1.0             # a [m]  PLACEHOLDER
  inertia_float_lever: 40.0     # float + lever + gyro masses about the joint, both axes [kg m^2]  PLACEHOLDER
  stiffness_yaw: 1926.2         # K3 [N m/rad]  PLACEHOLDER = K1 = rho g pi (d/2)^2 a^2 (no hydrostatic yaw spring)

water:
  density: 1000.0               # rho [kg/m^3]  PLACEHOLDER (fresh water)
  gravity: 9.81                 # g [m/s^2]

gyro:
  inertia_flywheel_polar: 0.10      # Jp [kg m^2]  PLACEHOLDER (thin disc)
  inertia_flywheel_diametral: 0.05  # Jd [kg m^2]  PLACEHOLDER (thin disc: Jp/2)
  inertia_ring_polar: 0.05          # [kg m^2]  PLACEHOLDER
  inertia_ring_diametral: 0.03      # [kg m^2]  PLACEHOLDER
  gear_ratio: 22.54                 # N = r2/r1 [-]  (seed: 70.82 rad/s / 3.14 rad/s)

pto:
  coupling_cc: 0.052            # c_c [N m s]  (seed value of the 4-DOF runs)
  generator_cg: 8.0e-4          # c_g [N m s]  PLACEHOLDER, calibrated (see calibration below)
  generator_location: flywheel  # flywheel (option A, default) | spin_shaft (option B), 4-DOF only

# Seed reproduction (docs/model.md §9): the seas and initial state with which the three seed targets
# hold together for generator_cg above. Chosen by scripts/calibrate_seed.py; see docs/model.md.
# The seas themselves are presets of config/sea_states.yaml (one source of truth).
calibration:
  harmonic_sea: harmonic_seed       # T = 2 s, eta0 = 0.1 m (seed Fig. 4/7)
  two_harmonic_sea: two_harmonic    # eta = 0.10 cos(pi t) + A2 cos(0.8 pi t + 0.7) m; A2 PLACEHOLDER, calibrated
  initial_ring: 3.5                 # psi(0) [rad]  PLACEHOLDER (calibrated: basin of attraction of the lock)
  initial_ring_speed: -1.0          # psi_dot(0) in units of omega0 [-]; the flywheel starts at N psi_dot(0)
