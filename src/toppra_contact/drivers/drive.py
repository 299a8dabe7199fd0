r"""The joint drives' own terms that an arm's torque interface leaves to its user, added to the feed-forward.

The real Franka takes link-side torques "without gravity and friction" (libfranka's ``franka::Torques``)
and adds g(q) of its own model: its joint torque control, closed on the joint torque sensors, hides the
rotors and compensates the friction, so the plan's τ − g(q) is the whole feed-forward (:data:`NONE`).
franky-sim (1.0.4) leaves out what its MuJoCo model (mujoco_menagerie's FR3) has beyond that; run there,
the command gets, at each row of the reference (:class:`FrankySimDrive`),

.. math:: \tau_{drive} = I_a \ddot q_r + d\,\dot q_r - f_{loss}(q_r, \dot q_r, \ddot q_r)
   + g_{MuJoCo}(q_r) - g_{franky\text{-}sim}(q_r)

as the arm's own joint controller would supply them (q̈_r by central differences of q̇_r, second order
in the step, and 0 at the last row, which is at rest and held):

- the rotor inertia (``armature``) and the viscous damping of its joints;
- their friction loss, as MuJoCo's solver applies it along the reference: MuJoCo's inverse dynamics
  (``mj_inverse``, contacts off) of q_r, q̇_r, q̈_r, its friction-loss constraints' forces. That
  constraint is not a Coulomb law of the velocity: soft (a 0.02 s time constant), it holds the
  velocity towards zero with up to the friction loss, so that a joint decelerating to reverse gets the
  opposite sign about 8 ms before it stops. A tanh(q̇_r / 0.05 rad/s) model of it was 0.85 N m short
  on joints 1 and 3 of the FR3 task (slow there) and turned 5 to 10 ms after it where joints 2 and 4
  reverse mid-stroke: the contact force dipped up to 14 % (docs/robot.md). Where it turns within a
  tick (2 × 1.137 N m), franky's 1 N m-a-tick limit of the command spreads it over three;
- the gravity its compensation misses: franky-sim adds g(q) of its own Pinocchio model (its
  ``fr3_clean.urdf`` and a 0.73 kg hand), while its MuJoCo model also carries the fingers (2 × 15 g) and
  link inertials of its own. On the FR3 task that is up to 0.145 N m on joint 2 and 0.12 N m on
  joint 4, which with the example gains sags the tool 0.1 to 0.24 mm (quasi-statically; 0.14 mm
  measured on the approach): it touched the table 23 ms early and bounced.
"""

from __future__ import annotations

import dataclasses
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from ..exceptions import ToppraContactError


class Drive:
    """No drive terms: the real arm's torque control supplies them itself."""

    def torque(self, q: np.ndarray, qd: np.ndarray, rate: float) -> np.ndarray:
        """τ_drive at each row of joint positions ``q`` and velocities ``qd`` (N, n) sampled at ``rate`` Hz."""
        return np.zeros_like(np.asarray(qd, dtype=float))

    def applied(self, reference):
        """The reference with τ_drive added to its command (for the stream only: ``check`` saw the plan's)."""
        tau = self.torque(reference.q, reference.qd, reference.rate)
        if not tau.any():
            return reference
        return dataclasses.replace(reference, tau_cmd=reference.tau_cmd + tau)

    def describe(self) -> str:
        return "none"


#: The real arm: its joint torque control does this itself.
NONE = Drive()


def _accelerations(qd: np.ndarray, rate: float) -> np.ndarray:
    return np.gradient(qd, 1.0 / rate, axis=0, edge_order=2) if qd.shape[0] > 2 else np.zeros_like(qd)


class FrankySimDrive(Drive):
    """franky-sim's FR3 joints: their MuJoCo model (``franky_sim/assets/fr3.xml``) and franky-sim's gravity model.

    The MJCF is compiled without its meshes and collision geoms: the bodies' inertials are explicit, and
    the joints' terms need no geometry.
    """

    def __init__(self, joints: tuple[str, ...]):
        try:
            import franky_sim
            import mujoco
            from franky_sim.constants import DEFAULT_HAND_INITIAL_WIDTH
            from franky_sim.mujoco_simulator import FrankaMujocoRobot
        except ImportError:
            raise ToppraContactError("franky-sim is not installed: pip install -e \".[franka]\"") from None
        self._mujoco = mujoco
        path = Path(franky_sim.__file__).parent / "assets" / "fr3.xml"
        root = ET.parse(path).getroot()
        for parent in list(root.iter()):
            for child in list(parent):
                if child.tag == "asset" or (child.tag == "geom" and (child.get("mesh") or child.get("type") == "mesh"
                                                                      or child.get("class") in ("visual", "collision"))):
                    parent.remove(child)
        model = mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))
        # the table's contact is the plan's, and a joint limit no feed-forward's: neither enters here
        model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT) | int(mujoco.mjtDisableBit.mjDSBL_LIMIT)
        self._model = model
        self._data = mujoco.MjData(model)
        dofs, qpos = [], []
        for joint in joints:
            index = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)
            if index < 0:
                raise ToppraContactError(f"{path}: no joint {joint}: this franky-sim is not the one tested (1.0.4)")
            dofs.append(int(model.jnt_dofadr[index]))
            qpos.append(int(model.jnt_qposadr[index]))
        self._dofs, self._qpos = dofs, qpos
        # the fingers where franky-sim starts them (their 30 g are part of the gravity it misses)
        for finger in ("finger_joint1", "finger_joint2"):
            index = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, finger)
            if index >= 0:
                self._data.qpos[model.jnt_qposadr[index]] = DEFAULT_HAND_INITIAL_WIDTH / 2.0
        self._friction_rows = int(mujoco.mjtConstraint.mjCNSTR_FRICTION_DOF)
        pick = lambda values: tuple(float(values[d]) for d in dofs)  # noqa: E731
        self.armature = pick(model.dof_armature)
        self.damping = pick(model.dof_damping)
        self.friction = pick(model.dof_frictionloss)
        try:
            # franky-sim's own gravity model, the one its torque control adds (BaseRobot.torque_control)
            sim_robot = FrankaMujocoRobot()
            self._pin_model = sim_robot._BaseRobot__model
        except AttributeError:
            raise ToppraContactError("franky-sim's robot has no gravity model where 1.0.4 keeps it: this franky-sim "
                                     "is not the one tested (1.0.4)") from None
        self._pin_data = self._pin_model.createData()

    def friction_force(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """MuJoCo's friction-loss force on each joint (N m, opposing the motion) along rows of q, q̇, q̈."""
        mujoco, model, data = self._mujoco, self._model, self._data
        out = np.zeros((q.shape[0], len(self._dofs)))
        for k in range(q.shape[0]):
            data.qpos[self._qpos] = q[k]
            data.qvel[:] = 0.0
            data.qvel[self._dofs] = qd[k]
            data.qacc[:] = 0.0
            data.qacc[self._dofs] = qdd[k]
            mujoco.mj_inverse(model, data)
            force = np.zeros(model.nv)
            rows = np.flatnonzero(data.efc_type[: data.nefc] == self._friction_rows)
            np.add.at(force, data.efc_id[rows], data.efc_force[rows])
            out[k] = force[self._dofs]
        return out

    def gravity_residual(self, q: np.ndarray) -> np.ndarray:
        """g(q) of the MuJoCo model minus franky-sim's compensation, at each row of ``q`` (N m)."""
        import pinocchio as pin

        mujoco, model, data = self._mujoco, self._model, self._data
        out = np.zeros((q.shape[0], len(self._dofs)))
        for k in range(q.shape[0]):
            data.qpos[self._qpos] = q[k]
            data.qvel[:] = 0.0
            data.qacc[:] = 0.0
            mujoco.mj_inverse(model, data)
            out[k] = data.qfrc_inverse[self._dofs] - pin.computeGeneralizedGravity(self._pin_model, self._pin_data, q[k])
        return out

    def torque(self, q: np.ndarray, qd: np.ndarray, rate: float) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        qd = np.asarray(qd, dtype=float)
        qdd = _accelerations(qd, rate)
        if qdd.shape[0]:
            # the last row is at rest and held so after it: its one-sided difference (0.12 rad/s^2 on joint 2
            # of the FR3 task) would hold MuJoCo's whole friction loss there, and the arm crept 0.3 mm/s
            qdd[-1] = 0.0
        return (np.asarray(self.armature) * qdd + np.asarray(self.damping) * qd
                - self.friction_force(q, qd, qdd) + self.gravity_residual(q))

    def describe(self) -> str:
        fmt = lambda values: "[" + ", ".join(f"{v:g}" for v in values) + "]"  # noqa: E731
        return (f"armature {fmt(self.armature)} kg m^2, damping {fmt(self.damping)} N m s/rad, friction loss "
                f"{fmt(self.friction)} N m (MuJoCo's, by its inverse dynamics), and the gravity its compensation misses")


def franky_sim_drive(joints: tuple[str, ...]) -> FrankySimDrive:
    """The drive terms of franky-sim's FR3 joints (:class:`FrankySimDrive`)."""
    return FrankySimDrive(joints)
