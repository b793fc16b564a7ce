"""Hydrodynamic moments on the float in lever coordinates (derivation in docs/model_hydro.md).

Conventions, written once here:

- Phasors follow capytaine's e^{−iωt}: a wave η(t) = Re[η̂ e^{−iωt}] [m] at the float's centre gives
  the moment M(t) = Re[X(ω) η̂ e^{−iωt}] [N m] with the excitation transfer X(ω) [N m per m].
- Body coordinates (the BEM data of ``config/hydro_bem.npz``): surge x along the wave direction,
  heave z up; forces F1 (surge), F3 (heave) [N] per unit motion [m, m/s, m/s²].
- Lever coordinates (what the dynamics uses): float_pitch φ1 with heave z = a·φ1, float_yaw φ3 with
  surge x = −a·φ3 (seed: u̇1 = −a φ̇3). Moments M1 = a·F3, M3 = −a·F1, so body coefficients (added
  mass, damping, radiation kernel) scale by a² with the same sign on both axes, and the excitation
  transfers are X_pitch = a·X3, X_yaw = −a·X1.
- The moments on the float::

      M1 = −K1 φ1 − a²A33∞ φ̈1 − (C·x_p + D φ̇1) − b_p φ̇1 + a F3,exc(t)
      M3 = −K3 φ3 − a²A11∞ φ̈3 − (C·x_y + D φ̇3) − b_y φ̇3 − a F1,exc(t)

  where x' = A·x + B·φ̇ are the radiation-memory states (``RadiationStateSpace``), b_p, b_y the extra
  linear damping (``damping_pitch``, ``damping_yaw``). The dynamics moves the a²A∞ terms to its mass
  matrix.
- Radiation kernel: K(s) = C (sI − A)⁻¹ B + D is the Laplace transfer from rate to memory moment; on
  s = iω it fits the BEM's K(iω) = B(ω) + iω(A(ω) − A∞) (Cummins/Ogilvie; this is the e^{+iωt} form of
  the real impulse response, the complex conjugate of the capytaine-convention phasor). Passivity:
  Re K(iω) = B_fit(ω) ≥ 0 for every ω.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Mapping

import numpy as np

from gyropto_ros.config import ConfigError, config_path, load_yaml, number, section

HYDRO_FILE = "hydro.yaml"


def _where(source: str | None) -> str:
    return f" in {source}" if source else ""


@dataclass(frozen=True, eq=False)
class RadiationStateSpace:
    """Radiation memory as a SISO state space in lever coordinates.

    Input the angular rate φ̇ [rad/s]; states x_r' = A·x_r + B·φ̇; memory moment −(C·x_r + D·φ̇) [N m].
    Shapes: A (n, n), B (n,), C (n,), D scalar [N m s/rad]. n = 0 is allowed (no memory: A, B, C empty).
    Validated: finite, consistent shapes, A Hurwitz (every eigenvalue has a negative real part).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: float = 0.0

    def __post_init__(self):
        A = np.array(self.A, dtype=float, ndmin=2) if np.size(self.A) else np.zeros((0, 0))
        B = np.array(self.B, dtype=float).reshape(-1)
        C = np.array(self.C, dtype=float).reshape(-1)
        n = A.shape[0]
        if A.shape != (n, n) or B.shape != (n,) or C.shape != (n,):
            raise ConfigError(f"RadiationStateSpace: shapes A {A.shape}, B {B.shape}, C {C.shape} do not agree "
                              "(need A (n, n), B (n,), C (n,))")
        D = float(self.D)
        if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B)) and np.all(np.isfinite(C)) and math.isfinite(D)):
            raise ConfigError("RadiationStateSpace: A, B, C, D must be finite")
        if n and np.max(np.linalg.eigvals(A).real) >= 0.0:
            raise ConfigError(f"RadiationStateSpace: A is not stable, eigenvalues {np.linalg.eigvals(A)}")
        for name, value in (("A", A), ("B", B), ("C", C)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "D", D)

    @property
    def n_states(self) -> int:
        return int(self.A.shape[0])

    def transfer(self, omega) -> np.ndarray:
        """K(iω) = C (iωI − A)⁻¹ B + D [N m s/rad] at ω [rad/s] (array in, complex array out)."""
        w = np.asarray(omega, dtype=float)
        flat = w.reshape(-1)
        out = np.full(flat.shape, self.D, dtype=complex)
        if self.n_states:
            # diagonalise once: K = Σ (C V)_i (V⁻¹ B)_i / (iω − λ_i) + D
            lam, V = np.linalg.eig(self.A)
            left = self.C @ V
            right = np.linalg.solve(V, self.B.astype(complex))
            out = out + (left * right)[None, :] @ (1.0 / (1j * flat[None, :] - lam[:, None]))
            out = out.reshape(-1)
        return out.reshape(w.shape)

    def scaled(self, factor: float) -> "RadiationStateSpace":
        """The same memory with its moment multiplied by ``factor`` (e.g. a² from body to lever coordinates)."""
        return RadiationStateSpace(self.A, self.B, self.C * factor, self.D * factor)

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], key: str, source: str | None = None) -> "RadiationStateSpace":
        """From a YAML mapping with ``A`` (list of rows), ``B``, ``C`` (lists) and ``D`` (number)."""
        sec = section(data, key, source)
        try:
            ss = cls(A=np.array(sec.get("A", []), dtype=float), B=np.array(sec.get("B", []), dtype=float),
                     C=np.array(sec.get("C", []), dtype=float), D=number(sec, "D", source, default=0.0))
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"radiation '{key}'{_where(source)}: {exc}") from exc
        return ss


@dataclass(frozen=True, eq=False)
class BemData:
    """BEM table of the float in body coordinates (``config/hydro_bem.npz``, made by scripts/hydro_bem.py).

    ``omega`` [rad/s] ascending; added masses [kg], damping [N s/m], excitation [N/m, complex,
    e^{−iωt}, wave along +x] for surge (1) and heave (3); ``added_mass_inf_*`` A∞ [kg]; the geometry and
    water the table was made for.
    """

    omega: np.ndarray
    added_mass_surge: np.ndarray
    added_mass_heave: np.ndarray
    damping_surge: np.ndarray
    damping_heave: np.ndarray
    excitation_surge: np.ndarray
    excitation_heave: np.ndarray
    added_mass_inf_surge: float
    added_mass_inf_heave: float
    diameter: float
    density: float
    gravity: float
    source: str | None = None

    def radiation_kernel(self, dof: str) -> np.ndarray:
        """K(iω) = B(ω) + iω(A(ω) − A∞) [N s/m] on ``omega``; ``dof`` 'surge' or 'heave'."""
        a = getattr(self, f"added_mass_{dof}")
        b = getattr(self, f"damping_{dof}")
        a_inf = getattr(self, f"added_mass_inf_{dof}")
        return b + 1j * self.omega * (a - a_inf)

    @cached_property
    def excitation_splines(self):
        """Cubic splines ((Re X1, Im X1), (Re X3, Im X3)) on [0, ω_max], with the ω = 0 hydrostatic end
        point X3(0) = ρ g π R², X1(0) = 0."""
        from scipy.interpolate import CubicSpline

        radius = self.diameter / 2.0
        w = np.concatenate(([0.0], self.omega))
        x3 = np.concatenate(([self.density * self.gravity * math.pi * radius ** 2], self.excitation_heave))
        x1 = np.concatenate(([0.0], self.excitation_surge))
        return ((CubicSpline(w, x1.real), CubicSpline(w, x1.imag)),
                (CubicSpline(w, x3.real), CubicSpline(w, x3.imag)))

    @classmethod
    def load(cls, path: str | os.PathLike) -> "BemData":
        p = config_path(path)
        try:
            with np.load(p) as z:
                data = {k: z[k] for k in z.files}
        except FileNotFoundError as exc:
            raise ConfigError(f"BEM file {p} does not exist (make it with scripts/hydro_bem.py)") from exc
        except (OSError, ValueError) as exc:
            raise ConfigError(f"BEM file {p} is not a readable .npz: {exc}") from exc
        arrays = ("omega", "added_mass_surge", "added_mass_heave", "damping_surge", "damping_heave",
                  "excitation_surge", "excitation_heave")
        scalars = ("added_mass_inf_surge", "added_mass_inf_heave", "diameter", "density", "gravity")
        missing = [k for k in arrays + scalars if k not in data]
        if missing:
            raise ConfigError(f"BEM file {p}: missing {', '.join(missing)}")
        omega = np.asarray(data["omega"], dtype=float)
        if omega.ndim != 1 or omega.size < 4 or np.any(np.diff(omega) <= 0) or omega[0] <= 0:
            raise ConfigError(f"omega in {p}: must be ≥ 4 positive, strictly increasing frequencies")
        out = {}
        for k in arrays:
            v = np.asarray(data[k], dtype=complex if k.startswith("excitation") else float)
            if v.shape != omega.shape or not np.all(np.isfinite(v)):
                raise ConfigError(f"{k} in {p}: must be {omega.size} finite values (one per omega)")
            v.setflags(write=False)
            out[k] = v
        for k in scalars:
            out[k] = float(data[k])
        return cls(**out, source=str(p))


@dataclass(frozen=True, eq=False)
class Hydrodynamics:
    """Hydrodynamic coefficients of the float in lever coordinates (module docstring for the equations).

    stiffness_pitch K1, stiffness_yaw K3 [N m/rad]; added_mass_pitch a²A33∞, added_mass_yaw a²A11∞
    [kg m²]; radiation_pitch, radiation_yaw (``RadiationStateSpace``); damping_pitch, damping_yaw extra
    linear damping [N m s/rad]; lever_length a [m]; bem the body-coordinate table behind X(ω);
    excitation_taper (ω_start, ω_end) [rad/s]: X(ω) is multiplied by a cosine taper from 1 at ω_start to
    0 at ω_end (≤ the table's last frequency) and is 0 above; excitation_preview, excitation_history [s]:
    the default windows of ``ElevationExcitation``.
    """

    stiffness_pitch: float
    stiffness_yaw: float
    added_mass_pitch: float
    added_mass_yaw: float
    radiation_pitch: RadiationStateSpace
    radiation_yaw: RadiationStateSpace
    damping_pitch: float
    damping_yaw: float
    lever_length: float
    bem: BemData
    excitation_taper: tuple[float, float]
    excitation_preview: float = 2.0
    excitation_history: float = 2.0
    source: str | None = None

    def __post_init__(self):
        src = self.source
        for key in ("stiffness_pitch", "stiffness_yaw", "added_mass_pitch", "added_mass_yaw", "damping_pitch",
                    "damping_yaw", "excitation_preview", "excitation_history"):
            number({key: getattr(self, key)}, key, src, ge=0)
        number({"lever_length": self.lever_length}, "lever_length", src, gt=0)
        w0, w1 = (float(v) for v in self.excitation_taper)
        if not (0 < w0 < w1 <= self.bem.omega[-1] * (1 + 1e-12)):
            raise ConfigError(f"excitation_taper = [{w0}, {w1}]{_where(src)}: need 0 < start < end <= "
                              f"{self.bem.omega[-1]} rad/s (the last BEM frequency)")
        object.__setattr__(self, "excitation_taper", (w0, w1))

    # excitation
    def excitation_transfer(self, omega):
        """(X_pitch, X_yaw)(ω) [N m per m of wave amplitude, complex, e^{−iωt}] = (a·X3, −a·X1).

        Between the BEM frequencies: cubic spline of the real and imaginary parts; below the first one
        down to ω = 0 the spline runs to the hydrostatic limit X3(0) = ρ g A_wp, X1(0) = 0; tapered to 0
        over ``excitation_taper``; 0 above it and for ω ≤ 0. Array in, arrays of its shape out.
        """
        x1, x3 = self.bem.excitation_splines
        w = np.asarray(omega, dtype=float)
        taper = self.excitation_window(w)
        inside = taper > 0
        wc = np.where(inside, w, 0.0)
        a = self.lever_length
        xp = np.where(inside, a * (x3[0](wc) + 1j * x3[1](wc)) * taper, 0.0)
        xy = np.where(inside, -a * (x1[0](wc) + 1j * x1[1](wc)) * taper, 0.0)
        return xp, xy

    def excitation_window(self, omega) -> np.ndarray:
        """The taper applied to X(ω) [-]: 1 on (0, ω_start], cosine to 0 at ω_end, 0 above and at ω ≤ 0."""
        w = np.asarray(omega, dtype=float)
        w0, w1 = self.excitation_taper
        x = np.clip((w - w0) / (w1 - w0), 0.0, 1.0)
        return np.where(w > 0, 0.5 * (1.0 + np.cos(np.pi * x)), 0.0)

    # radiation
    def radiation_kernel(self, omega):
        """(K_pitch, K_yaw)(iω) [N m s/rad] of the fitted state spaces (lever coordinates, without the
        extra damping)."""
        return self.radiation_pitch.transfer(omega), self.radiation_yaw.transfer(omega)

    def radiation_kernel_bem(self, omega=None):
        """(K_pitch, K_yaw) = a²·(K_heave, K_surge) of the BEM table on its frequencies (``omega`` None) or
        linearly interpolated [N m s/rad]."""
        a2 = self.lever_length ** 2
        kp, ky = self.bem.radiation_kernel("heave"), self.bem.radiation_kernel("surge")
        if omega is None:
            return a2 * kp, a2 * ky
        w = np.asarray(omega, dtype=float)
        grid = self.bem.omega
        return (a2 * (np.interp(w, grid, kp.real) + 1j * np.interp(w, grid, kp.imag)),
                a2 * (np.interp(w, grid, ky.real) + 1j * np.interp(w, grid, ky.imag)))

    @property
    def n_radiation_states(self) -> int:
        return self.radiation_pitch.n_states + self.radiation_yaw.n_states


def _device_value(device, name):
    if isinstance(device, Mapping):
        if name not in device:
            raise ConfigError(f"device mapping has no '{name}'")
        return device[name]
    return getattr(device, name)


def load_hydrodynamics(device=None, path: str | os.PathLike = HYDRO_FILE) -> Hydrodynamics:
    """Hydrodynamics of ``device`` from ``path`` (``config/hydro.yaml``) and the BEM file it names.

    ``device``: a ``DeviceParameters`` (default: ``load_device()``) or a mapping with the same names. Read:
    ``lever_length`` a, ``float_diameter`` d, ``float_cylinder_height`` c, ``water_density`` ρ,
    ``gravity`` g, ``stiffness_yaw`` K3, and ``stiffness_pitch`` K1 (if absent: ρ g A_wp a²). The BEM
    table must have been made for the same d, ρ, g (c = 0): ConfigError otherwise.
    """
    if device is None:
        from gyropto_ros.model.parameters import load_device

        device = load_device()
    p = config_path(path)
    src = str(p)
    data = load_yaml(p)
    bem_name = data.get("bem_file")
    if not isinstance(bem_name, str):
        raise ConfigError(f"bem_file = {bem_name!r} in {src}: must be the name of the BEM .npz in config/")
    bem = BemData.load(bem_name if os.path.isabs(bem_name) else p.parent / bem_name)

    a = float(_device_value(device, "lever_length"))
    d = float(_device_value(device, "float_diameter"))
    c = float(_device_value(device, "float_cylinder_height"))
    rho = float(_device_value(device, "water_density"))
    g = float(_device_value(device, "gravity"))
    dev_src = getattr(device, "source", None) or "the device parameters"
    for name, dev_value, bem_value in (("float_diameter", d, bem.diameter), ("water_density", rho, bem.density),
                                       ("gravity", g, bem.gravity)):
        if not math.isclose(dev_value, bem_value, rel_tol=1e-9):
            raise ConfigError(f"{name} = {dev_value} in {dev_src} differs from the BEM table {bem.source} "
                              f"({bem_value}): re-run scripts/hydro_bem.py and scripts/fit_radiation.py")
    if c != 0.0:
        raise ConfigError(f"float_cylinder_height = {c} in {dev_src}: the BEM table {bem.source} is for two "
                          "hemispheres (c = 0); re-run scripts/hydro_bem.py for this geometry")
    try:
        k1 = float(_device_value(device, "stiffness_pitch"))
    except (AttributeError, ConfigError):
        k1 = rho * g * (math.pi * d * d / 4.0 + d * c) * a * a

    a2 = a * a
    rad = section(data, "radiation", src)
    damping = section(data, "damping", src)
    taper = section(data, "excitation_taper", src)
    irf = section(data, "excitation_irf", src)
    return Hydrodynamics(
        stiffness_pitch=k1,
        stiffness_yaw=float(_device_value(device, "stiffness_yaw")),
        added_mass_pitch=a2 * bem.added_mass_inf_heave,
        added_mass_yaw=a2 * bem.added_mass_inf_surge,
        radiation_pitch=RadiationStateSpace.from_mapping(rad, "heave", src).scaled(a2),
        radiation_yaw=RadiationStateSpace.from_mapping(rad, "surge", src).scaled(a2),
        damping_pitch=a2 * number(damping, "heave", src, ge=0),
        damping_yaw=a2 * number(damping, "surge", src, ge=0),
        lever_length=a,
        bem=bem,
        excitation_taper=(number(taper, "start", src, gt=0), number(taper, "end", src, gt=0)),
        excitation_preview=number(irf, "preview", src, ge=0),
        excitation_history=number(irf, "history", src, ge=0),
        source=src,
    )


def passivity_crossings(ss: RadiationStateSpace, tol: float = 1e-9) -> np.ndarray:
    """Frequencies ω > 0 [rad/s] where Re K(iω) of ``ss`` changes sign (empty array: passive, provided
    Re K ≥ 0 somewhere; see ``is_passive``). Exact up to root finding: Re K(iω) = N(ω²)/|den(iω)|² with a
    real polynomial N, whose positive real roots of odd multiplicity are the crossings."""
    if ss.n_states == 0:
        return np.zeros(0)
    from scipy.signal import ss2tf

    num, den = ss2tf(ss.A, ss.B[:, None], ss.C[None, :], np.array([[ss.D]]))
    num = np.real(num[0])
    big = np.flatnonzero(np.abs(num) > 1e-12 * np.max(np.abs(num)))
    num = num[big[0]:] if big.size else num[-1:]
    den = np.real(den)
    # Re[P(iω) conj(Q(iω))] as a polynomial in ω (ascending); it is even, so a polynomial in x = ω²
    p_asc = num[::-1] * (1j) ** np.arange(num.size)
    q_asc = den[::-1] * (-1j) ** np.arange(den.size)
    real_part = np.real(np.convolve(p_asc, q_asc))
    even = real_part[::2].copy()
    even[np.abs(even) <= 1e-12 * np.max(np.abs(even))] = 0.0
    nz = np.flatnonzero(even)
    if nz.size == 0:
        return np.zeros(0)
    even = even[nz[0]:nz[-1] + 1]  # divide out x^k: the zero of Re K at ω = 0 is not a crossing
    roots = np.polynomial.polynomial.polyroots(even) if even.size > 1 else np.zeros(0)
    out = []
    for r in roots:
        if abs(r.imag) > 1e-9 * max(1.0, abs(r)) or r.real <= 0:
            continue
        x = r.real
        lo = np.polynomial.polynomial.polyval(x * (1 - 1e-6), even)
        hi = np.polynomial.polynomial.polyval(x * (1 + 1e-6), even)
        if lo * hi < 0:
            out.append(float(np.sqrt(x)))
    return np.array(sorted(out))


def is_passive(ss: RadiationStateSpace) -> bool:
    """True when Re K(iω) ≥ 0 for every ω ≥ 0 (no sign change, and non-negative at one test point)."""
    if ss.n_states == 0:
        return ss.D >= 0
    if passivity_crossings(ss).size:
        return False
    probe = np.geomspace(1e-3, 1e4, 71)
    return bool(np.all(ss.transfer(probe).real >= -1e-12 * max(1.0, np.max(np.abs(ss.transfer(probe))))))
