"""Vehicle and low-level controller parameters (SI units)."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class VehicleParams:
    """3-DOF (surge, sway, yaw) Fossen parameters of one AUV.

    Default: REMUS 100 class, as in Fossen's Python Vehicle Simulator
    (``remus100.py``, T. I. Fossen, github.com/cybergalactic/PythonVehicleSimulator):
    m = 31.03 kg, Iz = 4.028 kg m^2, added mass Xu' = -0.839 kg,
    Yv' = -29.44 kg, Nr' = -3.426 kg m^2, so M = diag(31.87, 60.47, 7.454) with
    x_g = 0.  Linear damping is M_ii / T_i with time constants T_surge = T_sway
    = 20 s and T_yaw = 1 s; quadratic drag Xuu = -6.11 kg/m, Yvv = -196 kg/m,
    Nrr = -28.9 kg m^2.  Hydrodynamic derivatives keep Fossen's sign convention
    (negative); the model uses their magnitudes as damping.

    Model realism, measured on this model (keep in mind when reading results):

    * Turning.  With the paper's w_max = 1 rad/s the AUV under the low-level
      controller turns on a circle about 3.2 m across at 1.5 m/s (steady
      state: r = 1 rad/s, sway -0.49 m/s).  A real REMUS 100 (Prestero 2001
      coefficients, 10-30 deg rudder) needs 8-13 m.  The paper's limits stay
      the defaults (``fisher.table1``); a lower ``w_max_radps`` in the env
      config gives a more realistic turn.
    * Open-loop instability.  The full Munk moment of the 3-DOF Coriolis term
      (from M, with m22 > m11) makes the open-loop sway-yaw plant unstable:
      the linearisation about straight running has an eigenvalue of
      +0.33 1/s at 0.5 m/s, +1.66 1/s at 1.5 m/s and +2.92 1/s at 2.4 m/s.
      Fossen's ``remus100.py`` drops those terms; here they are kept, and the
      yaw-rate loop of :class:`LowLevelParams` stabilises the vehicle.
    """

    mass_kg: float = 31.03
    iz_kgm2: float = 4.028
    x_udot_kg: float = -0.839
    y_vdot_kg: float = -29.44
    n_rdot_kgm2: float = -3.426
    t_surge_s: float = 20.0
    t_sway_s: float = 20.0
    t_yaw_s: float = 1.0
    x_uu_kg_per_m: float = -6.11
    y_vv_kg_per_m: float = -196.0
    n_rr_kgm2: float = -28.9
    # Optional mooring-like restoring term G = diag(g_x, g_y, g_psi) on eta; 0 in open water.
    g_x_n_per_m: float = 0.0
    g_y_n_per_m: float = 0.0
    g_psi_nm_per_rad: float = 0.0

    def __post_init__(self):
        for name in ("mass_kg", "iz_kgm2", "t_surge_s", "t_sway_s", "t_yaw_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"VehicleParams.{name} must be > 0, got {getattr(self, name)}")
        if self.m11 <= 0 or self.m22 <= 0 or self.m33 <= 0:
            raise ValueError("VehicleParams: rigid-body plus added mass must be positive on every axis")

    # Diagonal of M = M_RB + M_A (x_g = 0).
    @property
    def m11(self) -> float:
        return self.mass_kg - self.x_udot_kg

    @property
    def m22(self) -> float:
        return self.mass_kg - self.y_vdot_kg

    @property
    def m33(self) -> float:
        return self.iz_kgm2 - self.n_rdot_kgm2

    # Linear damping coefficients (N s/m, N m s/rad).
    @property
    def d_u(self) -> float:
        return self.m11 / self.t_surge_s

    @property
    def d_v(self) -> float:
        return self.m22 / self.t_sway_s

    @property
    def d_r(self) -> float:
        return self.m33 / self.t_yaw_s

    # Quadratic damping magnitudes.
    @property
    def d_uu(self) -> float:
        return abs(self.x_uu_kg_per_m)

    @property
    def d_vv(self) -> float:
        return abs(self.y_vv_kg_per_m)

    @property
    def d_rr(self) -> float:
        return abs(self.n_rr_kgm2)


REMUS100 = VehicleParams()


@dataclass(frozen=True)
class LowLevelParams:
    """Surge-speed and yaw-rate controller turning (v_des, w_des) into tau = [X, 0, N].

    The controller cancels the modelled damping and Coriolis terms and adds a
    proportional term with closed-loop time constants ``tau_u_s`` and ``tau_r_s``;
    the thrust and moment limits then make the real response lag the command,
    most visibly on large speed steps.  The limits let a REMUS 100 hold v_max =
    2.4 m/s (drag 39 N) and w_max = 1 rad/s at low speed (36 N m).
    """

    tau_u_s: float = 1.0
    tau_r_s: float = 0.3
    x_max_n: float = 50.0
    x_min_n: float = -25.0  # the propeller reverses with less thrust
    n_max_nm: float = 40.0

    def __post_init__(self):
        if not (self.tau_u_s > 0 and self.tau_r_s > 0):
            raise ValueError("LowLevelParams: tau_u_s and tau_r_s must be > 0")
        if not (self.x_max_n > 0 and self.n_max_nm > 0 and self.x_min_n <= 0):
            raise ValueError("LowLevelParams: need x_max_n > 0, n_max_nm > 0, x_min_n <= 0")
