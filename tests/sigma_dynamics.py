"""An independent check of sampled SIGMA torques against Pinocchio (shared by several tests)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .conftest import SIGMA


def assert_sigma_torques(d: dict, mu: float = 0.0, stride: int = 5) -> None:
    """tau = rnea(q, qd, qdd) - J^T (n - mu t) f_n on every ``stride``-th sample of ``d``.

    The model is read again from the URDF, n is the paper's circle's outward normal
    and t its counter-clockwise tangent, so nothing of the planner is reused.
    """
    model = pin.buildModelFromUrdf(str(SIGMA / "sigma.urdf"))
    data = model.createData()
    fid = model.getFrameId("tool")
    for i in range(0, d["t"].size, stride):
        q = d["q"][i]
        pin.framesForwardKinematics(model, data, q)
        p = data.oMf[fid].translation
        J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
        normal = np.array([p[0], p[1] - 1.5, 0.0]) / 0.5
        tangent = np.array([-normal[1], normal[0], 0.0])  # counter-clockwise about +z
        contact = J.T @ (normal - mu * tangent) * d["normal_force"][i]
        expected = pin.rnea(model, data, q, d["qd"][i], d["qdd"][i]) - contact
        np.testing.assert_allclose(d["tau"][i], expected, atol=1e-12)
