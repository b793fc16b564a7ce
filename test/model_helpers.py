"""Stand-ins for the hydrodynamics and excitation used by the model tests (test/test_model_*.py).

Numbers of the reference table of test/test_hydro.py (half-submerged sphere R = 0.25 m, lever a = 1 m). They
keep the model tests independent of the BEM data: the tests pin the mechanics, not the hydrodynamic coefficients.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class StateSpace:
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: float


@dataclass(frozen=True)
class SimpleHydro:
    stiffness_pitch: float
    stiffness_yaw: float
    added_mass_pitch: float = 16.5
    added_mass_yaw: float = 8.5
    radiation_pitch: StateSpace | None = None
    radiation_yaw: StateSpace | None = None


def one_state_radiation(gain, pole):
    """K(s) = gain·s/(s + pole): passive (Re K(iω) = gain ω²/(ω² + pole²) ≥ 0), zero at s = 0."""
    return StateSpace(np.array([[-pole]]), np.array([1.0]), np.array([-gain * pole]), gain)


def placeholder_hydro(device, radiation=True, stiffness_yaw=None):
    k1 = device.stiffness_pitch
    k3 = device.stiffness_yaw if stiffness_yaw is None else stiffness_yaw
    if not radiation:
        return SimpleHydro(k1, k3)
    return SimpleHydro(k1, k3, radiation_pitch=one_state_radiation(84.0, 4.0),
                       radiation_yaw=one_state_radiation(10.0, 6.0))


class HarmonicExcitation:
    """M(t) = Re Σ X_k η̂_k e^{−iω_k t} with X per component (N m/m); pitch from heave, yaw from −surge."""

    # the reference table at ω = π (a = 1 m): |X3| 1381 N/m at −4.3°, |X1| 446 N/m at −89°
    X_PITCH = 1381.0 * np.exp(-1j * np.deg2rad(4.3))
    X_YAW = -446.0 * np.exp(-1j * np.deg2rad(89.0))

    def __init__(self, omegas, amplitudes, phases, x_pitch=None, x_yaw=None):
        self.omega = np.atleast_1d(np.asarray(omegas, float))
        self.eta_hat = np.atleast_1d(np.asarray(amplitudes, float)) * np.exp(-1j * np.atleast_1d(phases))
        self.xp = self.X_PITCH if x_pitch is None else x_pitch
        self.xy = self.X_YAW if x_yaw is None else x_yaw

    def moments(self, t):
        t = np.asarray(t, float)
        e = np.exp(-1j * np.multiply.outer(t, self.omega)) @ self.eta_hat
        return np.real(self.xp * e), np.real(self.xy * e)

