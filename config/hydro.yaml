# Hydrodynamics of the float (PHYSICS.md §4; equations and conventions: docs/model_hydro.md).
# Body coordinates here (surge x along the waves, heave z up, per unit motion); load_hydrodynamics()
# multiplies by the lever: coefficients by a², excitation by ±a (gyropto_ros/model/hydro.py).
# The geometry and water (d, c, rho, g) and K1, K3 come from config/gyropto.yaml; the BEM table must
# have been made for the same d, rho, g (checked at load).

# BEM table made by scripts/hydro_bem.py (capytaine; requirements-dev.txt)
bem_file: hydro_bem.npz

# X(ω) is multiplied by a cosine taper from 1 at `start` to 0 at `end` [rad/s] (end <= last BEM frequency)
# and is 0 above: the BEM grid ends there. PLACEHOLDER band (a modelling choice, not a measured value).
excitation_taper:
  start: 16.0
  end: 20.0

# Windows of the excitation impulse response used on the η stream (ElevationExcitation) [s]:
# preview = how far ahead of a time the η samples must reach, history = how far back.
excitation_irf:
  preview: 2.0
  history: 2.0

# Extra linear damping [N s/m] (body coordinates, added to radiation). PLACEHOLDER (0: none needed for
# passivity of the fits below).
damping:
  heave: 0.0
  surge: 0.0

radiation:  # made by scripts/fit_radiation.py; body coordinates: rate [m/s] -> force [N]
  heave:
    order: 4
    # fit error vs BEM: max 2.47 %, rms 1.34 % of max|K|; passivity margin min Re K / max B = 1.17e-08
    # poles [1/s]: -4.983+7.94j, -4.983-7.94j, -3.063+3.476j, -3.063-3.476j
    A: [
       [-5.0189510801328501, 5.418750664708627, 4.5934291233352855, 1.0955406963234358],
       [-5.4187506647044943, -0.0074420275702320841, -0.14988383830767205, -0.046357137855301336],
       [-4.5934291233354134, -0.1498838383038037, -8.8277130524964385, -6.7619726481608122],
       [1.0955406963233842, 0.046357137854378963, 6.7619726481607332, -2.2388046541282094]]
    B: [17.268613200204715, 0.64166803428523433, 7.1352259147252903, -1.9379134636874431]
    C: [17.268613200204442, -0.64166803429926178, -7.1352259147250949, -1.9379134636875448]
    D: 0
  surge:
    order: 4
    # fit error vs BEM: max 1.76 %, rms 1.03 % of max|K|; passivity margin min Re K / max B = 4.21e-10
    # poles [1/s]: -2.442+6.09j, -2.442-6.09j, -7.087+9.59j, -7.087-9.59j
    A: [
       [-0.012517626267306492, 8.3143545063737125, 0.11757965956440342, 0.13712246826261082],
       [-8.3143545063782618, -7.3686197628778132, -2.3435216380176946, -3.7645691516285869],
       [-0.11757965956550717, -2.34352163801816, -1.9377052537944968, -8.4561309215643004],
       [0.13712246826532476, 3.76456915162882, 8.4561309215667499, -9.7391470462370471]]
    B: [-1.2052394947306264, -28.193245162108376, -5.0248732075644229, 6.8775930559245877]
    C: [1.2052394947117562, -28.193245162108493, -5.0248732075634441, -6.8775930559242724]
    D: 0
