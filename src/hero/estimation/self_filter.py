"""The robot's own body in its depth image: pixels on its arms and hands, found from the encoders.

Reaching for an object puts the hand in the head camera's view, beside the object: a grasp proposer that took
those points for the scene would see every grasp collide with the robot's own fingers, and a mask drawn around
the object would take in a finger. The robot knows where its links are — nominal FK of the measured joints — so
points within a margin of the spheres covering its links (``kinematics.spheres``) are dropped.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from hero.errors import InvalidInputError
from hero.kinematics.fk import Kinematics
from hero.kinematics.spheres import fit_spheres


class SelfFilter:
    """Which base-frame points lie on the robot in configuration ``q_body`` (see the module docstring)."""

    def __init__(self, kinematics: Kinematics, margin: float = 0.02):
        if not 0.0 <= margin <= 0.1:
            raise InvalidInputError(f"self-filter margin must lie in [0, 0.1] m, got {margin}")
        self.kinematics = kinematics
        self.margin = margin
        self._spheres = fit_spheres(kinematics.model, max_per_geom=2)

    def sphere_centres(self, q_body: NDArray) -> NDArray[np.float64]:
        """(S, 3) sphere centres in the pelvis frame."""
        s = self._spheres
        out = np.empty((len(s), 3))
        for b in np.unique(s.body):
            T = self.kinematics.T_pelvis_body(self.kinematics.model.body(int(b)).name, q_body)
            sel = s.body == b
            out[sel] = s.center[sel] @ T[:3, :3].T + T[:3, 3]
        return out

    def on_robot(self, points_base: NDArray, q_body: NDArray) -> NDArray[np.bool_]:
        """True for each point within ``margin`` of the robot's link spheres."""
        pts = np.asarray(points_base, float).reshape(-1, 3)
        hit = np.zeros(len(pts), dtype=bool)
        if not len(pts):
            return hit
        tree = cKDTree(pts)
        for c, r in zip(self.sphere_centres(q_body), self._spheres.radius):
            idx = tree.query_ball_point(c, r + self.margin)
            if idx:
                hit[idx] = True
        return hit

    def pixel_mask(self, depth: NDArray, K: NDArray, T_base_camera: NDArray, q_body: NDArray) -> NDArray[np.bool_]:
        """H×W: the depth pixels whose back-projected point lies on the robot (0 depth: never)."""
        d = np.asarray(depth, float)
        h, w = d.shape
        mask = np.zeros((h, w), dtype=bool)
        valid = np.isfinite(d) & (d > 0)
        if not valid.any():
            return mask
        centres = self.sphere_centres(q_body)
        reach = self._spheres.radius.max() + self.margin
        lo, hi = centres.min(axis=0) - reach, centres.max(axis=0) + reach
        rows, cols = np.nonzero(valid)
        z = d[rows, cols]
        p_cam = np.stack([(cols - K[0, 2]) / K[0, 0] * z, (rows - K[1, 2]) / K[1, 1] * z, z], axis=1)
        p = p_cam @ T_base_camera[:3, :3].T + T_base_camera[:3, 3]
        near = np.all((p >= lo) & (p <= hi), axis=1)  # only points near the robot's body are tested
        if near.any():
            tree = cKDTree(centres)
            dist, idx = tree.query(p[near], k=min(4, len(centres)))
            dist, idx = np.atleast_2d(dist), np.atleast_2d(idx)
            on = np.any(dist <= self._spheres.radius[idx] + self.margin, axis=1)
            sel = np.flatnonzero(near)[on]
            mask[rows[sel], cols[sel]] = True
        return mask
