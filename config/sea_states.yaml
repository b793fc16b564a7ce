# Sea-state presets of gyropto_ros: waves.load_sea_state(name, seed=None) and wave_node's `preset`.
# Units: SI (m, s, rad). Elevation η at the float reference point, positive up:
#   η(t) = r(t) Σ a_k cos(ω_k t + φ_k), r a cosine ramp 0 → 1 over ramp_duration [s] (0: none).
# kinds:
#   regular            period [s] (or omega [rad/s]), amplitude [m], phase [rad]
#   harmonics          components: list of {period [s] | omega [rad/s], amplitude [m], phase [rad]}
#   jonswap            hs [m], tp [s], gamma [-] (1..7), seed; optional n_components, band, jitter
#   pierson_moskowitz  hs, tp, seed; optional n_components, band, jitter
# Spectral seas use the IEC TS 62600-2 ed.2 Annex C.2 spectrum; synthesis in docs/waves.md.
# `defaults` apply to every spectral sea unless its entry overrides them.
defaults:
  n_components: 256     # >= 200 for presets
  band: [0.5, 5.0]      # × peak frequency 1/tp
  jitter: 0.9           # random position of each component inside its frequency bin (fraction of a bin)

sea_states:
  # The seed paper's harmonic case: T = 2 s, η0 = 0.1 m.
  harmonic_seed:
    kind: regular
    period: 2.0
    amplitude: 0.10
    phase: 0.0

  # Two-harmonic sea of the seed calibration (docs/model.md §9): η = 0.10 cos(πt) + 0.08 cos(0.8πt + 0.7) m.
  two_harmonic:
    kind: harmonics
    components:
      - {period: 2.0, amplitude: 0.10, phase: 0.0}
      - {period: 2.5, amplitude: 0.08, phase: 0.7}

  # Lab-scale irregular seas (Hs 0.05–0.2 m, Tp 1.6–2.5 s, γ 1–3.3), ramped in over 10 s.
  jonswap_default:
    kind: jonswap
    hs: 0.10
    tp: 2.0
    gamma: 3.3
    seed: 1
    ramp_duration: 10.0

  # The design sea of the main job (`gyropto demo`): strong enough that the calibrated placeholder device
  # synchronises (lock condition N c_g ≤ Jp ω0 Φc, docs/model.md §5; the lab seas above are too weak for it, see
  # docs/control.md §5). Hs is large for a 0.5 m float: a PLACEHOLDER until rig data sets the scale.
  jonswap_design:
    kind: jonswap
    hs: 0.50
    tp: 2.0
    gamma: 3.3
    seed: 1
    ramp_duration: 10.0

  jonswap_small:
    kind: jonswap
    hs: 0.05
    tp: 1.6
    gamma: 3.3
    seed: 2
    ramp_duration: 10.0

  jonswap_moderate:
    kind: jonswap
    hs: 0.15
    tp: 2.2
    gamma: 2.0
    seed: 3
    ramp_duration: 10.0

  jonswap_large:
    kind: jonswap
    hs: 0.20
    tp: 2.5
    gamma: 3.3
    seed: 4
    ramp_duration: 10.0

  jonswap_broad:
    kind: jonswap
    hs: 0.10
    tp: 2.0
    gamma: 1.0
    seed: 5
    ramp_duration: 10.0

  pm_default:
    kind: pierson_moskowitz
    hs: 0.10
    tp: 2.0
    seed: 6
    ramp_duration: 10.0
