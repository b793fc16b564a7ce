# Hydrodynamics of the float (equations and conventions: docs/model_hydro.md).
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
    weight_floor: 0.1  # residual weight 1/(|K| + floor·max|K|), scripts/fit_radiation.py
    # fit error vs BEM: max 2.99 %, rms 1.65 % of max|K|; damping B within 4.3 % on 1-8 rad/s (B > 5 % of max);
    # passive (exact check); min Re K / max B on 1e-3..1e4 rad/s = 1.34e-09
    # poles [1/s]: -4.374+7.008j, -4.374-7.008j, -2.319+2.673j, -2.319-2.673j
    A: [
       [-5.0106274817306105, 5.3920179775841124, 4.5772721815262267, 0.68077136678729921],
       [-5.3920179775847226, -0.0050863671576480618, -0.12063209950643024, -0.024714277446519071],
       [-4.577272181526217, -0.12063209950714131, -7.8504050364152986, -5.0699105179820236],
       [0.68077136678746653, 0.024714277446631603, 5.0699105179824464, -0.52067125215046017]]
    B: [17.286818414412867, 0.53470773022293816, 7.0561914254638172, -1.2317147476634802]
    C: [17.286818414412839, -0.53470773022066032, -7.0561914254638705, -1.2317147476631873]
    D: 0
  surge:
    order: 4
    weight_floor: 0.03  # residual weight 1/(|K| + floor·max|K|), scripts/fit_radiation.py
    # fit error vs BEM: max 2.91 %, rms 1.61 % of max|K|; damping B within 3.7 % on 1-8 rad/s (B > 5 % of max);
    # passive (exact check); min Re K / max B on 1e-3..1e4 rad/s = 3.37e-11
    # poles [1/s]: -5.394+7.959j, -5.394-7.959j, -2.25+5.396j, -2.25-5.396j
    A: [
       [-0.016037286728285693, 8.3146987901985039, 0.14836043166496365, 0.11127268126711218],
       [-8.3146987901980527, -7.5274901575545119, -2.6194915298510444, -2.7209686404766966],
       [-0.14836043166495058, -2.6194915298506709, -2.2605963224247101, -5.8777493934876412],
       [0.11127268126708376, 2.7209686404768458, 5.8777493934878224, -5.4854443621402753]]
    B: [-1.3702138884950328, -28.471169838542433, -5.5896531534596123, 4.9337070818241271]
    C: [1.3702138884959361, -28.4711698385426, -5.5896531534598255, -4.9337070818238598]
    D: 0
