"""Equations of motion of the GyroPTO: the 3-DOF model (seed eq. 3) and the 4-DOF model with the magnetic
coupling, with the linear hydrodynamic moments of docs/model_hydro.md. Derivation: docs/model.md.

Conventions (written once):

- Generalised coordinates q: float pitch φ1 and yaw φ3 about the universal joint [rad], ring angle ψ [rad]
  (about the lever axis b2), and in the 4-DOF model the flywheel angle ϑ [rad], measured relative to the
  ring frame about the spin axis s = sinψ·b1 + cosψ·b3. The spin axis turns by θ = N ψ (rolling, no slip).
- u = φ̇1 sinψ + φ̇3 cosψ (float angular velocity along s), v = ∂u/∂ψ = φ̇1 cosψ − φ̇3 sinψ.
- Kinetic energies (small-float-angle form):
  T3 = ½J1(φ̇1² + φ̇3²) + ½J3u² + Jp N ψ̇ u + ½J2 ψ̇²,
  T4 = ½J1(φ̇1² + φ̇3²) + ½J3u² + Jp ϑ̇ u + ½J2r ψ̇² + ½Jp ϑ̇².
- Generator torque M_g = c_g × (speed of the shaft it sits on, relative to the ring frame); its virtual work
  is −M_g δ(shaft angle). 3-DOF: shaft = spin axis = flywheel, Q = (0, 0, −N² c_g ψ̇). 4-DOF option A
  (``flywheel``, default): Q_ϑ = −c_g ϑ̇; option B (``spin_shaft``): Q_ψ = −N² c_g ψ̇.
  (The seed's eq. 3 also puts ±sinψ·M_g, cosψ·M_g on the float rows; with the stator in the ring frame the
  virtual work gives none, see docs/model.md.) Generator power P = M_g × shaft speed ≥ 0.
- Coupling torque M_c = c_c (ϑ̇ − N ψ̇) (positive opposing ϑ̇): δW = −M_c (δϑ − N δψ). Loss c_c·slip².
- Hydrodynamic moments (lever coordinates): M1 = −K1 φ1 − A_p φ̈1 − (C_p x_p + D_p φ̇1) + M1_exc,
  M3 = −K3 φ3 − A_y φ̈3 − (C_y x_y + D_y φ̇3) + M3_exc; radiation states x' = A x + B·rate. The added
  masses A_p, A_y join J1 on the diagonal of the mass matrix; extra linear damping (``damping_pitch``,
  ``damping_yaw``) is added to D.

State vector x (3-DOF drops ϑ, ϑ̇):
    4-DOF: [φ1, φ3, ψ, ϑ, φ̇1, φ̇3, ψ̇, ϑ̇, x_rad_pitch…, x_rad_yaw…]
    3-DOF: [φ1, φ3, ψ, φ̇1, φ̇3, ψ̇, x_rad_pitch…, x_rad_yaw…]

This module is the readable reference implementation (mass matrix and ``numpy.linalg.solve``); the
compiled kernel of ``integrator.py`` eliminates the same equations by hand and is tested against it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gyropto_ros.model.parameters import GENERATOR_LOCATIONS, DeviceParameters

# indices into the packed parameter vector shared with the compiled kernel
P_INERTIA_PITCH, P_INERTIA_YAW, P_J3, P_JP, P_J2, P_N, P_CG, P_K1, P_K3, P_DOF, P_GEN_SPIN = range(11)
N_PARAMS = 11


def stored_energy(device: DeviceParameters, ring_speed, flywheel_speed) -> np.ndarray:
    """½ J2r ψ̇² + ½ Jp ϑ̇² [J] from the ring's and the flywheel's speeds [rad/s]."""
    ring_speed, flywheel_speed = np.asarray(ring_speed), np.asarray(flywheel_speed)
    return 0.5 * device.inertia_ring_free * ring_speed ** 2 + 0.5 * device.inertia_flywheel_polar * flywheel_speed ** 2


@dataclass(frozen=True)
class Radiation:
    """A radiation state-space realisation flattened to 1-D arrays: x' = A x + B·rate, moment −(C·x + D·rate)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: float

    @property
    def n(self) -> int:
        return self.B.size

    @classmethod
    def from_state_space(cls, ss, damping: float = 0.0) -> Radiation:
        """From a RadiationStateSpace (or None: no memory) plus extra linear damping [N m s/rad] folded
        into D."""
        if ss is None:
            return cls(np.zeros((0, 0)), np.zeros(0), np.zeros(0), float(damping))
        B = np.asarray(ss.B, dtype=float).reshape(-1)
        n = B.size
        A = np.asarray(ss.A, dtype=float).reshape(n, n)
        C = np.asarray(ss.C, dtype=float).reshape(-1)
        D = float(np.asarray(ss.D, dtype=float).reshape(-1)[0]) if np.size(ss.D) else 0.0
        if C.size != n:
            raise ValueError(f"radiation C has {C.size} entries, B has {n}")
        return cls(A, B, C, D + float(damping))


class GyroptoModel:
    """The GyroPTO equations of motion (module docstring for conventions and the state vector).

    ``device``: DeviceParameters; ``hydro``: an object with ``stiffness_pitch`` K1 [N m/rad],
    ``stiffness_yaw`` K3 [N m/rad], ``added_mass_pitch``, ``added_mass_yaw`` [kg m²] and
    ``radiation_pitch``, ``radiation_yaw`` (RadiationStateSpace or None) in lever coordinates, and
    optionally ``damping_pitch``, ``damping_yaw`` [N m s/rad] (extra linear damping, added to D).
    ``dof``: 3 or 4. ``generator_location``: ``flywheel`` or ``spin_shaft`` (4-DOF; None = the device's).
    """

    def __init__(self, device: DeviceParameters, hydro, dof: int = 4, generator_location: str | None = None):
        if dof not in (3, 4):
            raise ValueError(f"dof = {dof!r}: must be 3 or 4")
        location = device.generator_location if generator_location is None else generator_location
        if location not in GENERATOR_LOCATIONS:
            raise ValueError(f"generator_location = {location!r}: must be one of {', '.join(GENERATOR_LOCATIONS)}")
        self.device = device
        self.hydro = hydro
        self.dof = dof
        self.generator_location = location
        self.rad_pitch = Radiation.from_state_space(getattr(hydro, "radiation_pitch", None),
                                                    getattr(hydro, "damping_pitch", 0.0))
        self.rad_yaw = Radiation.from_state_space(getattr(hydro, "radiation_yaw", None),
                                                  getattr(hydro, "damping_yaw", 0.0))
        self.n_mech = 2 * dof
        self.n_states = self.n_mech + self.rad_pitch.n + self.rad_yaw.n
        d = device
        p = np.zeros(N_PARAMS)
        p[P_INERTIA_PITCH] = d.inertia_float + float(hydro.added_mass_pitch)
        p[P_INERTIA_YAW] = d.inertia_float + float(hydro.added_mass_yaw)
        p[P_J3] = d.inertia_gyro
        p[P_JP] = d.inertia_flywheel_polar
        p[P_J2] = d.inertia_ring if dof == 3 else d.inertia_ring_free
        p[P_N] = d.gear_ratio
        p[P_CG] = d.generator_cg
        p[P_K1] = float(hydro.stiffness_pitch)
        p[P_K3] = float(hydro.stiffness_yaw)
        p[P_DOF] = dof
        p[P_GEN_SPIN] = 1.0 if (dof == 4 and location == "spin_shaft") else 0.0
        p.setflags(write=False)
        self.params = p

    # ---- layout -------------------------------------------------------------------------------------
    @property
    def state_names(self) -> tuple[str, ...]:
        pos = ["float_pitch", "float_yaw", "ring"] + (["flywheel"] if self.dof == 4 else [])
        vel = [f"{n}_speed" for n in pos]
        rad = [f"radiation_pitch_{i}" for i in range(self.rad_pitch.n)]
        rad += [f"radiation_yaw_{i}" for i in range(self.rad_yaw.n)]
        return tuple(pos + vel + rad)

    def _split(self, x):
        x = np.asarray(x, dtype=float)
        k = self.dof
        q, qd = x[..., :k], x[..., k:2 * k]
        xp = x[..., 2 * k:2 * k + self.rad_pitch.n]
        xy = x[..., 2 * k + self.rad_pitch.n:]
        return q, qd, xp, xy

    def initial_state(self, float_pitch=0.0, float_yaw=0.0, ring=0.0, ring_speed=0.0, flywheel=0.0,
                      flywheel_speed=None, float_pitch_speed=0.0, float_yaw_speed=0.0) -> np.ndarray:
        """State with the given angles [rad] and speeds [rad/s]; radiation states zero.
        ``flywheel_speed`` defaults to N·ring_speed (no slip); ignored by the 3-DOF model."""
        N = self.device.gear_ratio
        x = np.zeros(self.n_states)
        if self.dof == 4:
            fs = N * ring_speed if flywheel_speed is None else flywheel_speed
            x[:8] = [float_pitch, float_yaw, ring, flywheel, float_pitch_speed, float_yaw_speed, ring_speed, fs]
        else:
            x[:6] = [float_pitch, float_yaw, ring, float_pitch_speed, float_yaw_speed, ring_speed]
        return x

    # ---- equations of motion (reference implementation) ---------------------------------------------
    def mass_matrix(self, x) -> np.ndarray:
        """Mass matrix (added masses included) in the velocities of q."""
        p = self.params
        q, _, _, _ = self._split(x)
        s, c = np.sin(q[2]), np.cos(q[2])
        J3, Jp, N = p[P_J3], p[P_JP], p[P_N]
        M = np.zeros((self.dof, self.dof))
        M[0, 0] = p[P_INERTIA_PITCH] + J3 * s * s
        M[1, 1] = p[P_INERTIA_YAW] + J3 * c * c
        M[0, 1] = M[1, 0] = J3 * s * c
        M[2, 2] = p[P_J2]
        if self.dof == 3:
            M[0, 2] = M[2, 0] = Jp * N * s
            M[1, 2] = M[2, 1] = Jp * N * c
        else:
            M[0, 3] = M[3, 0] = Jp * s
            M[1, 3] = M[3, 1] = Jp * c
            M[3, 3] = Jp
        return M

    def radiation_moments(self, x):
        """Radiation (+ extra damping) moments' magnitudes C·x + D·rate for pitch and yaw [N m]; the moment on
        the float is minus this. One state → two floats; an (n, n_states) array → two arrays."""
        _, qd, xp, xy = self._split(x)
        rp, ry = self.rad_pitch, self.rad_yaw
        r1 = xp @ rp.C + rp.D * qd[..., 0]
        r3 = xy @ ry.C + ry.D * qd[..., 1]
        if np.ndim(x) == 1:
            return float(r1), float(r3)
        return r1, r3

    def coupling_torque(self, x, coupling_cc: float) -> float:
        """M_c = c_c (ϑ̇ − N ψ̇) [N m] (4-DOF; 0 for the 3-DOF model)."""
        if self.dof == 3:
            return 0.0
        _, qd, _, _ = self._split(x)
        return coupling_cc * (qd[3] - self.device.gear_ratio * qd[2])

    def rhs(self, t, x, coupling_cc: float, m1: float, m3: float) -> np.ndarray:
        """dx/dt at state ``x`` with coupling ``coupling_cc`` [N m s] and excitation moments m1, m3 [N m]."""
        p = self.params
        q, qd, xp, xy = self._split(x)
        s, c = np.sin(q[2]), np.cos(q[2])
        J3, Jp, N, cg = p[P_J3], p[P_JP], p[P_N], p[P_CG]
        d1, d3, dpsi = qd[0], qd[1], qd[2]
        u = d1 * s + d3 * c
        v = d1 * c - d3 * s
        r1, r3 = self.radiation_moments(x)
        Q1 = -p[P_K1] * q[0] - r1 + m1
        Q3 = -p[P_K3] * q[1] - r3 + m3
        if self.dof == 3:
            G = J3 * u + Jp * N * dpsi
            h = np.array([c * dpsi * G + s * J3 * v * dpsi,
                          -s * dpsi * G + c * J3 * v * dpsi,
                          -J3 * u * v])
            Q = np.array([Q1, Q3, -N * N * cg * dpsi])
        else:
            dth = qd[3]
            G = J3 * u + Jp * dth
            h = np.array([c * dpsi * G + s * J3 * v * dpsi,
                          -s * dpsi * G + c * J3 * v * dpsi,
                          -G * v,
                          Jp * v * dpsi])
            Mc = coupling_cc * (dth - N * dpsi)
            gen_spin = p[P_GEN_SPIN] > 0.5
            Qpsi = N * Mc - (N * N * cg * dpsi if gen_spin else 0.0)
            Qth = -Mc - (0.0 if gen_spin else cg * dth)
            Q = np.array([Q1, Q3, Qpsi, Qth])
        qdd = np.linalg.solve(self.mass_matrix(x), Q - h)
        rp, ry = self.rad_pitch, self.rad_yaw
        dxp = rp.A @ xp + rp.B * d1
        dxy = ry.A @ xy + ry.B * d3
        return np.concatenate((qd, qdd, dxp, dxy))

    # ---- outputs ------------------------------------------------------------------------------------
    def joint_positions(self, x) -> np.ndarray:
        """[φ1, φ3, ψ, θ = Nψ, ϑ] [rad] in contract order (3-DOF: flywheel = spin_axis)."""
        q, _, _, _ = self._split(x)
        N = self.device.gear_ratio
        fly = q[..., 3] if self.dof == 4 else N * q[..., 2]
        return np.stack([q[..., 0], q[..., 1], q[..., 2], N * q[..., 2], fly], axis=-1)

    def joint_velocities(self, x) -> np.ndarray:
        """[φ̇1, φ̇3, ψ̇, θ̇ = Nψ̇, ϑ̇] [rad/s] in contract order (3-DOF: flywheel = spin_axis)."""
        _, qd, _, _ = self._split(x)
        N = self.device.gear_ratio
        fly = qd[..., 3] if self.dof == 4 else N * qd[..., 2]
        return np.stack([qd[..., 0], qd[..., 1], qd[..., 2], N * qd[..., 2], fly], axis=-1)

    def generator_speed(self, x):
        """Speed of the generator shaft relative to the ring frame [rad/s]."""
        _, qd, _, _ = self._split(x)
        if self.dof == 4 and self.generator_location == "flywheel":
            return qd[..., 3]
        return self.device.gear_ratio * qd[..., 2]

    def pto_efforts(self, x, coupling_cc: float) -> tuple[float, float, float]:
        """(ring, spin_axis, flywheel) efforts [N m] at one state: the generalised PTO torques on ψ, θ and ϑ.

        4-DOF: coupling torque M_c = c_c (ϑ̇ − N ψ̇); on the spin axis +M_c, on the ring N·M_c, on the flywheel
        −M_c; the generator M_g = c_g ω_shaft brakes its shaft (−M_g on the flywheel, option A; −M_g on the
        spin axis and −N·M_g on the ring, option B). 3-DOF (rigid): −M_g on spin axis and flywheel, −N·M_g on
        the ring.
        """
        N = self.device.gear_ratio
        mg = self.device.generator_cg * float(self.generator_speed(x))
        if self.dof == 3:
            return -N * mg, -mg, -mg
        mc = float(self.coupling_torque(x, coupling_cc))
        if self.generator_location == "flywheel":
            return N * mc, mc, -mc - mg
        return N * (mc - mg), mc - mg, -mc

    def generator_power(self, x):
        """Generator power P = c_g ω_shaft² [W] (works on one state or an array of states)."""
        return self.device.generator_cg * self.generator_speed(x) ** 2

    def coupling_loss(self, x, coupling_cc):
        """Power dissipated in the magnetic coupling c_c (ϑ̇ − Nψ̇)² [W] (0 for 3-DOF)."""
        if self.dof == 3:
            return np.zeros(np.shape(x)[:-1]) if np.ndim(x) > 1 else 0.0
        _, qd, _, _ = self._split(x)
        slip = qd[..., 3] - self.device.gear_ratio * qd[..., 2]
        return np.asarray(coupling_cc) * slip ** 2

    def spin_energy(self, x) -> np.ndarray:
        """Kinetic energy stored in the ring's and the flywheel's spin, ½ J2r ψ̇² + ½ Jp ϑ̇² [J], per state (one
        state or an (n, n_states) array; always an array)."""
        v = self.joint_velocities(np.atleast_2d(x))
        return stored_energy(self.device, v[:, 2], v[:, 4])

    def energy(self, x):
        """Stored mechanical energy [J]: ½ q̇ᵀ M(q) q̇ (added masses included) + ½ K1 φ1² + ½ K3 φ3².
        Energy held in radiation states is not included (it is accounted as radiation work).
        One state or an (n, n_states) array."""
        p = self.params
        q, qd, _, _ = self._split(x)
        s, c = np.sin(q[..., 2]), np.cos(q[..., 2])
        d1, d3, dpsi = qd[..., 0], qd[..., 1], qd[..., 2]
        u = d1 * s + d3 * c
        J3, Jp, N = p[P_J3], p[P_JP], p[P_N]
        twice = p[P_INERTIA_PITCH] * d1 ** 2 + p[P_INERTIA_YAW] * d3 ** 2 + J3 * u ** 2 + p[P_J2] * dpsi ** 2
        if self.dof == 3:
            twice = twice + 2.0 * Jp * N * u * dpsi
        else:
            dth = qd[..., 3]
            twice = twice + 2.0 * Jp * u * dth + Jp * dth ** 2
        e = 0.5 * twice + 0.5 * p[P_K1] * q[..., 0] ** 2 + 0.5 * p[P_K3] * q[..., 1] ** 2
        return float(e) if np.ndim(e) == 0 else e
