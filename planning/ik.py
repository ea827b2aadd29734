"""Inverse kinematics with pinocchio: damped least squares within joint limits, several seeds.

Two goal modes: a full pose (position + orientation) or a position with a tool axis and free roll
about it (``axis_only``). Solutions near the seed (normally the current configuration) are preferred.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from core.frames import SHEARS_TCP
from planning.config import IKConfig
from planning.robot_model import RobotModel


@dataclass
class IKResult:
    q: np.ndarray | None
    position_error: float
    orientation_error: float
    iterations: int

    @property
    def ok(self) -> bool:
        return self.q is not None


def check_pose(T: np.ndarray, name: str = "target") -> np.ndarray:
    T = np.asarray(T, dtype=float)
    if T.shape != (4, 4):
        raise ValueError(f"{name}: expected a 4x4 transform, got shape {T.shape}")
    if not np.all(np.isfinite(T)):
        raise ValueError(f"{name}: contains non-finite values")
    R = T[:3, :3]
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise ValueError(f"{name}: rotation part is not a rotation matrix")
    return T


LIMIT_INSET = 5e-3  # solutions stay this far (rad) inside the joint limits, so timing splines cannot cross them


class IKSolver:
    def __init__(self, robot: RobotModel, cfg: IKConfig | None = None, frame: str = SHEARS_TCP) -> None:
        self.robot = robot
        self.cfg = cfg or IKConfig()
        self.frame = frame
        self.fid = robot.frame_id(frame)
        self._model = robot.model
        self._data = robot.model.createData()
        self._lam2I = (self.cfg.damping**2) * np.eye(6)

    def _error(self, q: np.ndarray, T: np.ndarray, axis_only: bool) -> tuple[np.ndarray, np.ndarray, float, float]:
        J = pin.computeFrameJacobian(self._model, self._data, q, self.fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        M = self._data.oMf[self.fid]  # updated by computeFrameJacobian
        p_err = T[:3, 3] - M.translation
        if axis_only:
            z_cur, z_des = M.rotation[:, 2], T[:3, 2]
            w_err = np.cross(z_cur, z_des)
            P = np.eye(3) - np.outer(z_cur, z_cur)
            J = np.vstack([J[:3], P @ J[3:]])
            ang = float(np.arccos(min(1.0, max(-1.0, float(z_cur @ z_des)))))
        else:
            w_err = pin.log3(T[:3, :3] @ M.rotation.T)
            ang = math.sqrt(float(w_err @ w_err))
        return np.concatenate([p_err, w_err]), J, math.sqrt(float(p_err @ p_err)), ang

    def solve_from(self, T: np.ndarray, q0: np.ndarray, axis_only: bool = False) -> IKResult:
        """DLS from one seed; joint limits enforced by clamping each step. Gives up early when the error
        stops shrinking (a seed stuck at a limit or a singularity)."""
        c = self.cfg
        lo, hi = self.robot.lower + LIMIT_INSET, self.robot.upper - LIMIT_INSET
        q = np.minimum(np.maximum(np.asarray(q0, float), lo), hi)
        tol_p, tol_o = c.position_tolerance_m, math.radians(c.orientation_tolerance_deg)
        pe = oe = math.inf
        best = math.inf
        stall = 0
        for it in range(c.max_iterations):
            e, J, pe, oe = self._error(q, T, axis_only)
            if pe <= tol_p and oe <= tol_o:
                return IKResult(q, pe, oe, it)
            err = pe + 0.1 * oe
            if err < best * 0.98:
                best, stall = err, 0
            else:
                stall += 1
                if stall >= 12:
                    break
            dq = J.T @ np.linalg.solve(J @ J.T + self._lam2I, e)
            n = float(np.max(np.abs(dq)))
            if n > c.max_step_rad:
                dq *= c.max_step_rad / n
            q = np.minimum(np.maximum(q + dq, lo), hi)
        return IKResult(None, pe, oe, it + 1)

    def solve(self, T: np.ndarray, q_near: np.ndarray, axis_only: bool = False,
              rng: np.random.Generator | None = None,
              accept: Callable[[np.ndarray], bool] | None = None,
              extra_seeds: list[np.ndarray] | None = None, all_solutions: bool = False,
              seeds: int | None = None) -> list[np.ndarray]:
        """Solutions from several seeds (q_near, extra seeds, named configurations, random), each accepted by
        ``accept`` (e.g. collision-free), sorted by distance to q_near; just the first one unless
        ``all_solutions``. An empty list means no solution was found."""
        T = check_pose(T)
        q_near = self.robot.check_q(q_near, "q_near")
        rng = rng or np.random.default_rng(0)
        n_seeds = (self.cfg.seeds if seeds is None else seeds) + len(extra_seeds or [])
        seed_list = [q_near, *(extra_seeds or [])]
        for name in ("detect", "home"):
            seed_list.append(self.robot.named(name))
        while len(seed_list) < n_seeds:
            seed_list.append(self.robot.random_configuration(rng, 0.1))
        found: list[np.ndarray] = []
        for seed in seed_list[:n_seeds]:
            r = self.solve_from(T, seed, axis_only)
            if not r.ok:
                continue
            assert r.q is not None  # r.ok
            q = self._unwind(r.q, q_near)
            if accept is not None and not accept(q):
                continue
            if any(np.max(np.abs(q - f)) < 1e-3 for f in found):
                continue
            found.append(q)
            if not all_solutions and np.max(np.abs(q - q_near)) < 1.0:
                break
        found.sort(key=lambda q: float(np.sum(np.abs(q - q_near))))
        return found if all_solutions else found[:1]

    def _unwind(self, q: np.ndarray, q_near: np.ndarray) -> np.ndarray:
        """Continuous joints (+-2 pi) take the turn closest to q_near when that stays within limits."""
        q = q.copy()
        for j in (0, 2, 4, 6):
            for k in (-1, 1):
                alt = q[j] + k * 2 * np.pi
                if self.robot.lower[j] <= alt <= self.robot.upper[j] and abs(alt - q_near[j]) < abs(q[j] - q_near[j]):
                    q[j] = alt
        return q
