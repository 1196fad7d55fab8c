"""The moving obstacles' drive (``sct_drake.scene.obstacles``): a stiff PD on a free body's pose with
velocity feed-forward, as a spatial force at its centre of mass (no LeafSystem here)."""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform

from sct_drake.geometry.so3 import rotation_vector


class PoseDriveLaw:
    """``F = m (wn^2 (p_d - p) + 2 zeta wn (v_d - v))`` at the centre of mass and the same on the
    rotation, ``tau = I_W (wn^2 log(R_d R^T) + 2 zeta wn (w_d - w))`` with the body's rotational
    inertia about its centre of mass in the world frame (each axis its own moment: one gain for
    all would make a slender body's light axis unstable); gravity is off for the
    obstacles, so nothing else is needed. Explicit, held for one plant step: stable while
    ``wn * time_step`` stays well below 1 (10 Hz and 4 ms give 0.25)."""

    def __init__(self, mass: float, I_Bcm_B: np.ndarray, p_BoBcm_B: np.ndarray, *, frequency_hz: float, damping_ratio: float):
        wn = 2.0 * np.pi * frequency_hz
        self.kp, self.kd = mass * wn**2, mass * 2.0 * damping_ratio * wn
        self.k, self.d = wn**2, 2.0 * damping_ratio * wn
        self.I_Bcm_B = np.asarray(I_Bcm_B, dtype=float)
        self.p_BoBcm_B = np.asarray(p_BoBcm_B, dtype=float)

    def wrench(
        self, X_WB: RigidTransform, V_WB: tuple[np.ndarray, np.ndarray], X_WD: RigidTransform, V_WD: tuple[np.ndarray, np.ndarray]
    ) -> tuple[np.ndarray, np.ndarray]:
        """(torque, force) in the world frame, applied at the centre of mass, that drive the body
        pose ``X_WB`` with spatial velocity ``V_WB = (w, v)`` (of its origin) onto ``X_WD``, ``V_WD``."""
        p_cm = X_WB.multiply(self.p_BoBcm_B)
        p_cm_desired = X_WD.multiply(self.p_BoBcm_B)
        r = X_WB.rotation().multiply(self.p_BoBcm_B)
        v_cm = V_WB[1] + np.cross(V_WB[0], r)
        v_cm_desired = V_WD[1] + np.cross(V_WD[0], X_WD.rotation().multiply(self.p_BoBcm_B))
        force = self.kp * (p_cm_desired - p_cm) + self.kd * (v_cm_desired - v_cm)
        error = rotation_vector(X_WD.rotation(), X_WB.rotation())
        R = X_WB.rotation().matrix()
        torque = R @ self.I_Bcm_B @ R.T @ (self.k * error + self.d * (V_WD[0] - V_WB[0]))
        return torque, force
