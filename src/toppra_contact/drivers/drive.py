r"""The joint drives' own terms that an arm's torque interface leaves to its user, added to the feed-forward.

The real Franka takes link-side torques "without gravity and friction" (libfranka's ``franka::Torques``):
its joint torque control, closed on the joint torque sensors, hides the rotors and compensates the
friction, so the plan's τ − g(q) is the whole feed-forward (:data:`NONE`). franky-sim's MuJoCo joints
(mujoco_menagerie's FR3) have a rotor inertia (``armature``), viscous damping and a friction loss that its
server does not compensate; run there, the command gets

.. math:: \tau_{drive} = I_a \ddot q_r + d\,\dot q_r + f_c \tanh(\dot q_r / \varepsilon)

of the reference (q̈_r by central differences of q̇_r, second order in the step), as the arm's own
joint controller would supply them. Without it the FR3 task's tool strays 2.3 mm from its path on
franky-sim (docs/robot.md).
"""

from __future__ import annotations

import dataclasses
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..exceptions import ToppraContactError

#: rad/s: the velocity over which the Coulomb term turns from -f_c to f_c (tanh's scale). Tried on the FR3
#: task on franky-sim: where joints 2 and 4 reverse mid-stroke, the contact force dipped 19 % (one tick) at
#: 0.002, 17 % at 0.01, 13 % at 0.05 and 11 % at 0.1, the tool's path deviation 0.34, 0.43, 0.68 and 1.18 mm.
VELOCITY_EPSILON = 0.05


@dataclass(frozen=True)
class Drive:
    """Per joint: rotor inertia ``armature`` (kg m²), viscous ``damping`` (N m s/rad), Coulomb ``friction`` (N m)."""

    armature: tuple[float, ...]
    damping: tuple[float, ...]
    friction: tuple[float, ...]

    def torque(self, qd: np.ndarray, rate: float) -> np.ndarray:
        """τ_drive at each row of joint velocities ``qd`` (N, n) sampled at ``rate`` Hz."""
        qd = np.asarray(qd, dtype=float)
        qdd = np.gradient(qd, 1.0 / rate, axis=0, edge_order=2) if qd.shape[0] > 2 else np.zeros_like(qd)
        return (np.asarray(self.armature) * qdd + np.asarray(self.damping) * qd
                + np.asarray(self.friction) * np.tanh(qd / VELOCITY_EPSILON))

    def applied(self, reference):
        """The reference with τ_drive added to its command (for the stream only: ``check`` saw the plan's)."""
        if not any(self.armature) and not any(self.damping) and not any(self.friction):
            return reference
        return dataclasses.replace(reference, tau_cmd=reference.tau_cmd + self.torque(reference.qd, reference.rate))

    def describe(self) -> str:
        fmt = lambda values: "[" + ", ".join(f"{v:g}" for v in values) + "]"  # noqa: E731
        return f"armature {fmt(self.armature)} kg m^2, damping {fmt(self.damping)} N m s/rad, friction {fmt(self.friction)} N m"


#: The real arm: its joint torque control does this itself.
NONE = Drive((0.0,) * 7, (0.0,) * 7, (0.0,) * 7)


def franky_sim_drive(joints: tuple[str, ...]) -> Drive:
    """The drive terms of franky-sim's FR3 joints, read from its own MJCF (``franky_sim/assets/fr3.xml``).

    The model is compiled without its meshes (they are not needed for the joints' parameters).
    """
    try:
        import franky_sim
        import mujoco
    except ImportError:
        raise ToppraContactError("franky-sim is not installed: pip install -e \".[franka]\"") from None
    path = Path(franky_sim.__file__).parent / "assets" / "fr3.xml"
    root = ET.parse(path).getroot()
    for parent in list(root.iter()):
        for child in list(parent):
            if child.tag == "asset" or (child.tag == "geom" and (child.get("mesh") or child.get("type") == "mesh"
                                                                  or child.get("class") in ("visual", "collision"))):
                parent.remove(child)
    model = mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))
    dofs = []
    for joint in joints:
        index = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)
        if index < 0:
            raise ToppraContactError(f"{path}: no joint {joint}: this franky-sim is not the one tested (1.0.4)")
        dofs.append(int(model.jnt_dofadr[index]))
    pick = lambda values: tuple(float(values[d]) for d in dofs)  # noqa: E731
    return Drive(pick(model.dof_armature), pick(model.dof_damping), pick(model.dof_frictionloss))
