"""Where the model's own assumptions hold: the float's pitch and yaw angles and its heave against the limits
of the small-angle, linear-hydrodynamics model (docs/envelope.md, "Validity").

The model has no heave degree of freedom: the float sits on a lever of length ``a`` and its vertical motion
is the lever's pitch, ``z = a·φ1`` (docs/model.md). What the linear hydrostatics see is the float's draft
change, its heave relative to the water surface at the float, ``δ = z − η``. The limits:

- ``MAX_ANGLE`` 15° on the significant pitch and yaw amplitudes: the model uses the small-angle form of the
  universal joint's kinematics, whose neglected terms grow as ``1 − cos φ ≈ φ²/2`` (3.4 % at 15°, 13 % at
  30°), the size of the model's other known errors (the radiation fit's 8 %). With ``a = 1 m`` and a
  0.25 m float radius, 15° of pitch is also ``a·sin 15° = 0.26 m`` of heave, about the float's radius.
- ``MAX_DRAFT_FRACTION`` 0.5 of the radius on the significant ``δ``: for the half-submerged sphere the
  restoring force is ``ρ g π (R² δ − δ³/3)``, so the linear term is off by ``(δ/R)²/3`` (8 % at R/2); at
  ``δ = R`` the float leaves the water or is fully submerged and nothing linear is left.

Significant amplitude = 2σ (the mean of the highest third of the amplitudes of a narrow-band Gaussian
process); peaks are the largest |value| seen and are reported, not flagged (over a few hundred waves they run
1.5–2× the significant value).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

MAX_ANGLE = math.radians(15.0)  # [rad] significant pitch and yaw amplitudes
MAX_DRAFT_FRACTION = 0.5  # significant draft change |z − η| as a fraction of the float radius


@dataclass(frozen=True)
class FloatMotion:
    """Significant (2σ) and peak amplitudes of the float's motion over a record. Angles [rad], lengths [m]."""

    pitch_significant: float
    pitch_peak: float
    yaw_significant: float
    yaw_peak: float
    heave_significant: float  # z = a·φ1
    heave_peak: float
    draft_significant: float  # δ = z − η
    draft_peak: float
    radius: float

    def problems(self) -> list[str]:
        """Why the record lies outside the model's assumptions (empty: inside)."""
        out = []
        for name, sig, peak in (("pitch", self.pitch_significant, self.pitch_peak),
                                ("yaw", self.yaw_significant, self.yaw_peak)):
            if sig > MAX_ANGLE:
                out.append(f"significant {name} {math.degrees(sig):.1f}° > {math.degrees(MAX_ANGLE):.0f}° "
                           f"(peak {math.degrees(peak):.1f}°)")
        if self.draft_significant > MAX_DRAFT_FRACTION * self.radius:
            out.append(f"significant heave against the surface {self.draft_significant:.3f} m > "
                       f"{MAX_DRAFT_FRACTION:g} × radius {self.radius:g} m (peak {self.draft_peak:.3f} m)")
        return out

    @property
    def valid(self) -> bool:
        return not self.problems()

    def as_dict(self) -> dict:
        return asdict(self)


def _significant(x: np.ndarray) -> float:
    return float(2.0 * np.std(x)) if x.size > 1 else 0.0


def _peak(x: np.ndarray) -> float:
    return float(np.max(np.abs(x))) if x.size else 0.0


def float_motion(pitch, yaw, elevation, lever: float, radius: float) -> FloatMotion:
    """Statistics of a record: pitch φ1 and yaw φ3 [rad], the surface elevation η at the float [m] (same
    instants), lever length ``a`` and float radius [m]. Samples need not be evenly spaced for σ to be
    estimated (a diagnostics task samples the state now and then)."""
    pitch, yaw, eta = (np.asarray(v, dtype=float) for v in (pitch, yaw, elevation))
    if not (pitch.shape == yaw.shape == eta.shape and pitch.ndim == 1):
        raise ValueError("pitch, yaw and elevation must be 1-D arrays of one length")
    heave = lever * pitch
    draft = heave - eta
    return FloatMotion(_significant(pitch), _peak(pitch), _significant(yaw), _peak(yaw), _significant(heave),
                       _peak(heave), _significant(draft), _peak(draft), float(radius))
