"""Online identification of the float's inertia J1 from the encoders and the wave preview, for the predictive
mode's model of the device (docs/control.md §2, "The float identified").

The float's equations of motion (docs/model.md; lever coordinates, u = φ̇1 sinψ + φ̇3 cosψ, G = J3 u + Jp ϑ̇
the gyro's angular momentum along the spin axis, r = C·x + D·rate the radiation moments, M the excitation):

    (J1 + A33∞) φ̈1 + d/dt[sinψ · G] = −K1 φ1 − r1 + M1
    (J1 + A11∞) φ̈3 + d/dt[cosψ · G] = −K3 φ3 − r3 + M3

integrated over a window [a, b]:

    J1 · Δφ̇1 = −K1 ∫φ1 dt − ∫C·x dt − D Δφ1 + ∫M1 dt − A33∞ Δφ̇1 − Δ[sinψ · G]

and the same about the vertical axis with cosψ: each window gives two rows of a least-squares fit, forgetting
with time constant ``memory``. With G = Jp (u + ϑ̇) − Jd u (Jd the flywheel's diametral inertia) the rows are
linear in J1 and Jp together:

    J1 · Δφ̇1 + Jp · Δ[sinψ (u + ϑ̇)] = −K1 ∫φ1 dt − ∫C·x dt − D Δφ1 + ∫M1 dt − A33∞ Δφ̇1 + Jd Δ[sinψ u]

so the same rows give J1 alone with a given Jp (``estimate``: the law's, identified or configured, as each update
had it) or J1 and Jp fitted together (``joint``). The Jp of the joint fit is the gyroscopic moment's: a coupling
driver that applies g × its command scales the flywheel's identification (``identify.PlantIdentifier``: Jp/g,
c_g/g) but not this one, so their ratio measures g. The rates at the window's ends are central differences over
``span`` samples each side, or quartic slopes over them (as ``identify.PlantIdentifier``'s, the same
``law_identify_rate_span`` and ``law_identify_rate_method``); the integrals are trapezoids over the samples.
Everything else is the model's: K1, K3, the added masses and the radiation realisation (the hydrodynamics the
controller is given), the radiation states the observer integrates from the float's rates
(``predict.StateObserver``) and the excitation of the wave preview by the model's impulse response
(``ElevationExcitation``, on the preview's grid).

So J1 identified is the float's inertia as the model's hydrodynamics see it: an error in K1 or in the
excitation ends up in it, which on a rig makes it an effective inertia, right for the model's motion rather
than the float's own. In the batch twin (the same hydrodynamics) J1 alone comes within 1–3 % of the simulated
float on the tuning seas, and up to 5 % off where a miscalibrated coupling driver scales the law's Jp; the joint
fit's J1 within 2.5 % there, and the two Jp's ratio within a few per cent of the driver's gain (docs/control.md
§2, §5).
"""

from __future__ import annotations

import math

import numpy as np

from gyropto_ros.control.identify import HALF_SPAN, MIN_INDEPENDENCE, check_rates, in_identified_range, slope_weights


class FloatIdentifier:
    """Least-squares J1 [kg m²] of the ``model``'s float from windows of ``window`` s, forgetting with time
    constant ``memory`` s; ``update`` takes the samples an observer logged since the last call."""

    def __init__(self, model, window: float, memory: float, span: int = HALF_SPAN, method: str = "central"):
        self.window, self.memory = float(window), float(memory)
        check_rates(span, method)
        self.span, self.method = int(span), method
        hydro, device = model.hydro, model.device
        self.stiffness = (float(hydro.stiffness_pitch), float(hydro.stiffness_yaw))
        self.added = (float(hydro.added_mass_pitch), float(hydro.added_mass_yaw))
        self.feedthrough = (model.rad_pitch.D, model.rad_yaw.D)
        self.flywheel_diametral = float(device.inertia_flywheel_diametral)
        self.configured = float(device.inertia_float)
        self.configured_flywheel = float(device.inertia_flywheel_polar)
        # the normal equations of the rows x J1 + z Jp = y: Σ x², Σ x z, Σ z², Σ x y, Σ z y; and Σ x (y − Jp z)
        # with the Jp each update was given (J1 alone)
        self.xx = self.xz = self.zz = self.xy = self.zy = self.x_given = 0.0
        self.weight = 0.0  # [s] of windows behind it (forgotten alike)
        self.start: int | None = None  # the observer's sample that opens the next window
        self.epoch = None  # the observer's ``resets`` when ``start`` was set

    def configure(self, window: float, memory: float, span: int = HALF_SPAN, method: str = "central") -> None:
        """The windows' length and memory [s], and the rates' span [samples each side] and method
        (``identify.slope_weights``); a new span or method starts the next window afresh (the rows so far
        stand)."""
        self.window, self.memory = float(window), float(memory)
        if (int(span), method) != (self.span, self.method):
            check_rates(span, method)  # (a bad one raises before anything changes)
            self.span, self.method, self.start = int(span), method, None

    def estimate(self) -> float | None:
        """J1 [kg m²] of the rows so far, each with the Jp its update was given in G; None before any."""
        return float(self.x_given / self.xx) if self.xx > 0.0 else None

    def joint(self) -> tuple[float, float] | None:
        """(J1, Jp) [kg m²] fitted together from the rows so far; None while they cannot separate the two."""
        det = self.xx * self.zz - self.xz * self.xz
        if not (self.xx > 0.0 and self.zz > 0.0 and det > MIN_INDEPENDENCE * self.xx * self.zz):
            return None
        return (float((self.zz * self.xy - self.xz * self.zy) / det),
                float((self.xx * self.zy - self.xz * self.xy) / det))

    def inertia(self, min_time: float) -> float:
        """J1 [kg m²] for the model (``estimate``): identified once ``min_time`` s of windows is behind it and
        within ``IDENTIFIED_RANGE`` of the configured one, else the configured."""
        if self.weight < min_time:
            return self.configured
        return self._within(self.estimate(), self.configured) or self.configured

    def inertia_and_flywheel(self, min_time: float) -> tuple[float, float | None]:
        """(J1, Jp) [kg m²] of the joint fit for the model once ``min_time`` s of windows is behind it, each within
        ``IDENTIFIED_RANGE`` of the configured; else the configured J1 and None for Jp (the caller's stands)."""
        found = self.joint() if self.weight >= min_time else None
        if found is None:
            return self.configured, None
        j1 = self._within(found[0], self.configured)
        jp = self._within(found[1], self.configured_flywheel)
        if j1 is None or jp is None:
            return self.configured, None
        return j1, jp

    @staticmethod
    def _within(value: float | None, configured: float) -> float | None:
        if value is None or not in_identified_range(value / configured):
            return None
        return value

    def update(self, observer, preview, excitation, flywheel_polar: float) -> int:
        """Add the windows the ``observer``'s log (a ``StateObserver``) completes since the last call, where the
        ``preview`` (a ``WavePreview``) gives their excitation through ``excitation`` (an ``ElevationExcitation``
        on its grid); ``flywheel_polar``: the Jp [kg m²] of G for J1 alone. Returns the windows added."""
        span = self.span
        first = observer.first_kept + span  # the first sample with a central rate
        last = observer.written - 1 - span  # the last
        if self.epoch != observer.resets or self.start is None or self.start < first:
            self.start, self.epoch = first, observer.resets
        if last - self.start < 1 or preview.first is None:
            return 0
        lo = self.start - span
        stamps, angles, outputs = observer.samples(lo, last + span + 1)
        # the samples whose excitation the preview gives: M at grid sample n needs n − n_history … n + n_preview
        dt = excitation.sample_period
        held_from = (preview.first + excitation.n_history) * dt
        held_to = (preview.first + len(preview.eta) - 1 - excitation.n_preview) * dt
        usable = np.flatnonzero((stamps >= held_from) & (stamps <= held_to))
        begin = max(self.start - lo, int(usable[0]) if usable.size else len(stamps))
        end = min(last - lo, int(usable[-1]) if usable.size else -1)
        if end - begin < 1:
            return 0
        ends = self._window_ends(stamps, begin, end)
        if not ends:
            self.start = lo + begin
            return 0
        bounds = np.array([begin] + ends)  # the windows' ends: [bounds[i], bounds[i + 1]]
        t = stamps[bounds]
        excitation_integral = self._excitation_integrals(preview, excitation, t)
        rates = _rates(stamps, angles, bounds, span, self.method)
        spans = np.diff(stamps)
        psi = angles[bounds, 2]
        u = rates[:, 0] * np.sin(psi) + rates[:, 1] * np.cos(psi)
        spin = u + rates[:, 4]  # G = Jp · spin − Jd · u
        momentum = (flywheel_polar - self.flywheel_diametral) * u + flywheel_polar * rates[:, 4]  # G, the given Jp
        rows = []  # per axis: x, z, y and y − Jp z with the given Jp, one entry per window
        for axis, lever in ((0, np.sin(psi)), (1, np.cos(psi))):
            dx = np.diff(rates[:, axis])
            moment = (-self.stiffness[axis] * np.diff(_cumulative(angles[:, axis], spans)[bounds])
                      - np.diff(_cumulative(outputs[:, axis], spans)[bounds])
                      - self.feedthrough[axis] * np.diff(angles[bounds, axis]) + excitation_integral[axis])
            base = moment - self.added[axis] * dx
            rows.append((dx, np.diff(lever * spin), base + self.flywheel_diametral * np.diff(lever * u),
                         base - np.diff(lever * momentum)))
        (x0, z0, y0, g0), (x1, z1, y1, g1) = rows
        sums = np.array((x0 * x0 + x1 * x1, x0 * z0 + x1 * z1, z0 * z0 + z1 * z1, x0 * y0 + x1 * y1,
                         z0 * y0 + z1 * y1, x0 * g0 + x1 * g1)).T.tolist()
        for length, (xx, xz, zz, xy, zy, xg) in zip(np.diff(t).tolist(), sums, strict=True):
            forget = math.exp(-length / self.memory)
            self.xx = forget * self.xx + xx
            self.xz = forget * self.xz + xz
            self.zz = forget * self.zz + zz
            self.xy = forget * self.xy + xy
            self.zy = forget * self.zy + zy
            self.x_given = forget * self.x_given + xg
            self.weight = forget * self.weight + length
        self.start = lo + ends[-1]
        return len(ends)

    @staticmethod
    def _excitation_integrals(preview, excitation, t) -> np.ndarray:
        """(2, len(t) − 1): ∫ M1, ∫ M3 [N m s] over [t[i], t[i + 1]], M the moments at the preview's grid samples
        (the impulse response's taps on them) joined by straight lines."""
        dt = excitation.sample_period
        # (a stamp on the grid may divide to just below or above its index: within 1e-9 it is on it)
        n0, n1 = int(math.floor(t[0] / dt + 1e-9)), int(math.ceil(t[-1] / dt - 1e-9))
        lo = n0 - excitation.n_history - preview.first
        eta = np.asarray(preview.eta[lo:n1 + excitation.n_preview + 1 - preview.first])
        out = np.empty((2, len(t) - 1))
        for c in range(2):
            m = np.correlate(eta, excitation.taps[c], mode="valid")  # at samples n0 … n1
            area = np.concatenate(([0.0], np.cumsum(0.5 * (m[1:] + m[:-1]) * dt)))  # ∫ from sample n0
            k = np.clip(np.floor(t / dt + 1e-9).astype(int) - n0, 0, len(m) - 2)
            x = t - (n0 + k) * dt
            slope = (m[k + 1] - m[k]) / dt
            out[c] = np.diff(area[k] + m[k] * x + 0.5 * slope * x * x)
        return out

    def _window_ends(self, stamps, begin: int, end: int) -> list[int]:
        """The samples that close the windows from ``begin`` on, each the first ``window`` s after the last,
        up to ``end``."""
        ends, a = [], begin
        while True:
            b = int(np.searchsorted(stamps, stamps[a] + self.window - 1e-9, side="left"))
            if b > end:
                return ends
            ends.append(b)
            a = b


def _cumulative(values, spans) -> np.ndarray:
    """The trapezoid ∫ of ``values`` from the first sample to each (``spans``: the samples' intervals [s])."""
    return np.concatenate(([0.0], np.cumsum(0.5 * (values[1:] + values[:-1]) * spans)))


def _rates(stamps, angles, at, span: int, method: str = "central") -> np.ndarray:
    """Rates [rad/s] of the five angles at the samples ``at`` over ``span`` samples each side, by ``method``
    (``identify.slope_weights``)."""
    before, after = at - span, at + span
    if method == "central":
        return (angles[after] - angles[before]) / (stamps[after] - stamps[before])[:, None]
    around = at[:, None] + np.arange(-span, span + 1)  # (windows' ends, k)
    w = slope_weights(stamps[around] - stamps[at][:, None], method)
    return np.einsum("ik,ika->ia", w, angles[around] - angles[at][:, None, :])
