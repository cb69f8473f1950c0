"""How well each triangulated joint is known: a 3x3 covariance from its own views (:func:`joint_uncertainty`).

The covariance is the inverse of the Fisher information of the joint's inlier detections: each view adds
``J^T J / sigma^2``, with ``J`` the 2x3 Jacobian of its projection at the point. Few views, rays close to
parallel (depth poorly fixed) or large reprojection residuals all show as a large covariance, in metres, in
the direction they leave loose. The pixel noise ``sigma`` is the joint's own residual spread (with the
degrees of freedom a 3D point takes), never below ``pixel_floor_px``; a detector's idea of where a joint is
differs from the anatomical joint by a few centimetres whatever the views, which ``joint_floor_m`` adds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from skills.physiology.triangulation import Camera, SkeletonFit


def json_number(value: float | None) -> float | None:
    """A float for JSON, None for NaN."""
    return None if value is None or not math.isfinite(value) else round(float(value), 6)


@dataclass(frozen=True)
class JointUncertainty:
    """One joint: its inlier views, residual, the views' angular spread and the point's covariance (m^2)."""

    joint: str
    inliers: int
    swapped: int
    rival: int
    spread_deg: float
    rms_error_px: float
    covariance: np.ndarray  # 3 x 3, NaN when the joint has no point
    reason: str  # why the joint has no point ('' when it has one)

    @property
    def sigma_m(self) -> float:
        """The loosest direction's standard deviation in metres (NaN without a point)."""
        if not np.all(np.isfinite(self.covariance)):
            return math.nan
        return float(np.sqrt(np.linalg.eigvalsh(self.covariance)[-1]))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {"joint": self.joint, "inliers": self.inliers, "swapped": self.swapped, "rival": self.rival,
                "spread_deg": json_number(self.spread_deg), "rms_error_px": json_number(self.rms_error_px),
                "sigma_m": json_number(self.sigma_m), "reason": self.reason}


def joint_uncertainties(names: Sequence[str], skeleton: SkeletonFit, cameras: Sequence[Camera], *,
                        pixel_floor_px: float, joint_floor_m: float) -> list[JointUncertainty]:
    """Every joint's covariance from the views that support it (see the module), all joints at once."""
    nan = np.full((3, 3), np.nan)
    if not cameras:
        return [JointUncertainty(n, 0, 0, 0, 0.0, math.nan, nan, f.reason) for n, f in zip(names, skeleton.joints)]
    p = np.stack([cam.projection for cam in cameras])  # (n, 3, 4)
    used = np.array([f.inliers if f.point is not None else np.zeros(len(cameras), bool) for f in skeleton.joints])
    points = np.nan_to_num(skeleton.points)
    h = np.einsum("nik,jk->jni", p, np.concatenate([points, np.ones((len(points), 1))], axis=1))  # (J, n, 3)
    depth = np.where(np.abs(h[..., 2:3]) < 1e-12, 1e-12, h[..., 2:3])
    jac = (p[None, :, :2, :3] - (h[..., :2] / depth)[..., None] * p[None, :, 2:3, :3]) / depth[..., None]
    info = np.einsum("jn,jnki,jnkl->jil", used.astype(float), jac, jac)  # (J, 3, 3), unit pixel noise
    errors = np.array([np.where(u, f.errors, 0.0) for u, f in zip(used, skeleton.joints)])
    count = used.sum(axis=1)
    sigma = np.maximum(np.sqrt((errors**2).sum(axis=1) / np.maximum(2 * count - 3, 1)), pixel_floor_px)
    rms = np.sqrt((errors**2).sum(axis=1) / np.maximum(count, 1))
    rays = np.array([cam.centre for cam in cameras])[None] - points[:, None]  # (J, n, 3)
    rays /= np.maximum(np.linalg.norm(rays, axis=-1, keepdims=True), 1e-12)
    cosines = np.where(used[:, :, None] & used[:, None, :], np.einsum("jad,jbd->jab", rays, rays), 1.0)
    spread = np.degrees(np.arccos(np.clip(cosines.min(axis=(1, 2)), -1.0, 1.0)))
    eig = np.linalg.eigvalsh(info)  # all joints in one call: a call per 3x3 matrix costs more than its work
    posed = eig[:, 0] > 1e-12 * np.maximum(eig[:, -1], 1e-300)
    covariances = sigma[:, None, None] ** 2 * np.linalg.inv(np.where(posed[:, None, None], info, np.eye(3)))
    covariances += joint_floor_m**2 * np.eye(3)
    out = []
    for j, (name, fit) in enumerate(zip(names, skeleton.joints)):
        swapped = 0 if fit.swapped is None else int(fit.swapped.sum())
        if fit.point is None:
            out.append(JointUncertainty(name, 0, 0, 0, 0.0, math.nan, nan, fit.reason))
            continue
        out.append(JointUncertainty(name, int(count[j]), swapped, fit.rival, float(spread[j]), float(rms[j]),
                                    covariances[j] if posed[j] else nan, "" if posed[j] else "its rays are parallel"))
    return out
