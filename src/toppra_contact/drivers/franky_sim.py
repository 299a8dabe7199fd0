r"""franky-sim with a task's table in its MuJoCo scene: a Franka FR3 to run a plan on before the arm.

franky-sim (1.0.4) serves the libfranka network protocol on a loopback address, an FR3 in MuJoCo
behind it, torque commands gravity-compensated as on the real arm (its own Pinocchio model of the FR3
and the Franka Hand's load, which leaves out what its MuJoCo model has beyond it:
:class:`~.drive.FrankySimDrive`). Its scene is an ElementTree (``MujocoSimulator.worldbody``) that takes
extra geoms before it starts; here it gets:

- the task's plane as a box ("the table"), its top :data:`~..analysis.mujoco_engine.BALL_RADIUS`
  below the surface, and a ball of that radius on the hand at the task's tool point, so that the
  contact's distance is the tool point's distance to the surface, as in ``verify --engine mujoco``;
- one explicit contact pair between the two, frictionless unless the task gives μ: no other part of
  the arm touches the table. The pair has MuJoCo's default time constant (``solref`` 0.02 s, damping
  ratio 1) and a constant impedance 0.6 (``solimp``). At 10 N the ball sinks 0.12 mm into it, which
  the joint impedance resists: the force runs 1.9 % below the plan's. Stiffer contacts bounced where
  the tangential approach skims the table before the touch-down: at 0.005 s (0.1 ms steps) 5.3 N and
  13 ticks off the table after the planned touch-down, at 0.002 s 10.9 N and 18 ticks; at 1 ms steps,
  (0.001 s; 0.3) bounced 337 N for one step, (0.02 s; MuJoCo's 0.9-0.95) left the table a step every
  20-30 ms.

Two things franky-sim does its own way are changed here, both on the simulator's side of the wire:

- **Its step.** franky-sim integrates each 1 ms tick in one MuJoCo step, whose first-order integrator
  puts the position q̈ h² / 2 ahead of the velocity's integral each step (measured from the plan's
  exact state: exactly that). With MuJoCo's own inverse dynamics as the feed-forward (offline, no
  table) the FR3 task's joints were up to 1.0 mrad off and the tool 0.19 mm, 0.08 mm above its path
  where it comes down to the table; on franky-sim it touched 19 to 23 ms late. At 0.1 ms steps:
  0.09 mrad, 0.03 mm, 0.005 mm. Here each tick is :data:`SUBSTEPS` steps of 0.1 ms, the command held
  over the tick as before (:class:`Scene`'s ``substeps``).
- **Its clock.** franky-sim steps on the wall clock, holding the last command when the next is late.
  Here, during a motion, each tick waits for the client's answer to the state before it (lockstep,
  up to :data:`COMMAND_TIMEOUT`), so that a loaded machine delays the run and never changes it; the
  ticks are paced at 1 ms otherwise, as franky-sim paces them.

The server runs in a process of its own (:class:`SimulatedArm`), so that its 1 kHz loop does not share
the interpreter lock with the driver's callbacks, and records each tick's joint positions, the
contact's normal force (``mj_contactForce``), the tool point and which state the command answered,
written to a ``.npz`` file when it stops. The client's log rows are matched to those ticks by their
joint positions, which the server sends bit for bit (:func:`forces_at`).
"""

from __future__ import annotations

import argparse
import json
import os
import select
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..exceptions import ToppraContactError

#: The franky-sim model's bodies: the arm's joints, and the hand, whose frame is the FR3 URDF's fr3_hand.
SIM_JOINTS = tuple(f"fr3_joint{k}" for k in range(1, 8))
HAND_FRAME = "fr3_hand"
#: s, how long the server may take to build its scene and bind its address.
START_TIMEOUT = 120.0
#: Half sizes (m) of the table's box along its plane, and its thickness.
TABLE_HALF = (0.6, 0.6, 0.02)
#: s: franky-sim's tick, one state sent and one command taken.
TICK = 0.001
#: Physics steps a tick (:class:`Scene`'s default): 0.1 ms steps rather than franky-sim's one of 1 ms, whose
#: first-order integrator runs the position ahead of the velocity's integral (the module's docstring).
SUBSTEPS = 10
#: s a tick waits for the client's command during a motion (lockstep) before it steps without one, as
#: franky-sim does (holding the last): a client gone or stalled slows the simulation, it does not stop it.
COMMAND_TIMEOUT = 0.1


class SimulationError(ToppraContactError):
    """franky-sim is not installed, cannot model the task, or did not start."""


@dataclass(frozen=True)
class Scene:
    """What is added to franky-sim's scene, in the world frame (the arm's base at the origin).

    Attributes:
        point, normal: The table's plane (m; unit normal into free space).
        tool: The tool point in the hand's frame (m).
        friction: Coulomb's μ of the pair (0: frictionless, condim 1).
        initial_q: The arm's joint positions when the simulation starts (rad), or None: franky-sim's.
        solref, solimp: The table contact's MuJoCo parameters.
        substeps: Physics steps a 1 ms tick (:data:`SUBSTEPS`; 1 is franky-sim's own).
        lockstep: During a motion, each tick waits for the command that answers the state before it
            (up to :data:`COMMAND_TIMEOUT`), so that the simulation never steps on a command held
            because the client was late; off, franky-sim steps on the wall clock.
    """

    point: tuple[float, float, float]
    normal: tuple[float, float, float]
    tool: tuple[float, float, float]
    friction: float = 0.0
    initial_q: tuple[float, ...] | None = None
    solref: tuple[float, ...] = (0.02, 1.0)
    solimp: tuple[float, ...] = (0.6, 0.6, 0.001, 0.5, 2.0)
    substeps: int = SUBSTEPS
    lockstep: bool = True

    def to_json(self) -> str:
        return json.dumps(self.__dict__)

    @classmethod
    def from_json(cls, text: str) -> "Scene":
        data = json.loads(text)
        return cls(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in data.items()})


def task_scene(task, robot, initial_q=None) -> Scene:
    """The scene of a task on the FR3: its one plane surface and its tool point in the hand's frame."""
    import pinocchio as pin

    from ..geometry.surfaces import Plane

    names = tuple(robot.model.names)[1:]
    if names != SIM_JOINTS:
        raise SimulationError(
            f"franky-sim simulates a Franka FR3 (joints {', '.join(SIM_JOINTS)}); the task's robot has joints "
            f"{', '.join(names)}: plan the task for robots/fr3/fr3.urdf"
        )
    surfaces = {id(c.surface): c for c in task.contacts}
    if len(surfaces) != 1 or not isinstance(task.contacts[0].surface, Plane):
        raise SimulationError("franky-sim's scene here holds one table: the task needs exactly one plane surface")
    contact = task.contacts[0]
    model = robot.model
    data = model.createData()
    q = robot.q_reference if getattr(robot, "q_reference", None) is not None else pin.neutral(model)
    pin.framesForwardKinematics(model, data, q)
    hand = data.oMf[model.getFrameId(HAND_FRAME)]
    tool = hand.actInv(robot.frame_position(q))
    surface = contact.surface
    return Scene(
        point=tuple(float(x) for x in surface.point),
        normal=tuple(float(x) for x in surface.normal_vector),
        tool=tuple(float(x) for x in tool),
        friction=float(contact.friction),
        initial_q=None if initial_q is None else tuple(float(x) for x in initial_q),
    )


def _add_scene(sim, scene: Scene) -> None:
    """The table and the tool's ball into franky-sim's MJCF, before it starts."""
    from ..analysis.mujoco_engine import BALL_RADIUS, _quaternion_z_to

    n = np.asarray(scene.normal, dtype=float)
    n /= np.linalg.norm(n)
    centre = np.asarray(scene.point) - (BALL_RADIUS + TABLE_HALF[2]) * n
    quat = _quaternion_z_to(n)
    fmt = lambda v: " ".join(f"{x:.17g}" for x in v)  # noqa: E731
    ET.SubElement(sim.worldbody, "geom", name="table", type="box", size=fmt(TABLE_HALF), pos=fmt(centre),
                  quat=fmt(quat), contype="0", conaffinity="0", rgba="0.6 0.5 0.4 1")
    hand = next((b for b in sim.scene.iter("body") if b.get("name") == "robot0_hand"), None)
    if hand is None:
        raise SimulationError("franky-sim's scene has no body robot0_hand: this franky-sim is not the one tested (1.0.4)")
    ET.SubElement(hand, "geom", name="tool_ball", type="sphere", size=f"{BALL_RADIUS:.17g}", pos=fmt(scene.tool),
                  contype="0", conaffinity="0", mass="0", rgba="0.9 0.2 0.2 1")
    ET.SubElement(hand, "site", name="tool_point", pos=fmt(scene.tool), size="0.001")
    contact = sim.scene.find("contact")
    condim = "3" if scene.friction > 0.0 else "1"
    mu = f"{scene.friction:.17g} {scene.friction:.17g} 0.005 0.0001 0.0001"
    ET.SubElement(contact, "pair", geom1="tool_ball", geom2="table", condim=condim, friction=mu,
                  solref=fmt(scene.solref), solimp=fmt(scene.solimp))


class _Recorder:
    """Each tick's joint positions, the ball's normal force on the table, the tool point, and the command's lag.

    The lag is how many states the command in force is behind the last one sent (0: it answered it; 1:
    the client's answer came late and the one before was held). The tool point is MuJoCo's of the
    positions the tick's last physics step started from (``mj_step`` computes positions before it
    integrates), and so is the contact.
    """

    def __init__(self, sim):
        import mujoco

        self._mujoco = mujoco
        self.rows: list[tuple] = []
        self._sim = sim
        self._ready = False

    def _setup(self, sim) -> None:
        mujoco = self._mujoco
        model = sim.model
        self._qpos = [int(model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"robot0_{j}")])
                      for j in SIM_JOINTS]
        self._ball = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "tool_ball")
        self._table = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "table")
        self._site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tool_point")
        self._force = np.zeros(6)
        self._server = sim.robots[0].server
        self._ready = True

    def __call__(self, sim) -> None:
        if not self._ready:
            self._setup(sim)
        data = sim.data
        normal = 0.0
        for k in range(data.ncon):
            c = data.contact[k]
            if {int(c.geom1), int(c.geom2)} == {self._ball, self._table}:
                self._mujoco.mj_contactForce(sim.model, data, k, self._force)
                normal += float(self._force[0])
        server = self._server
        # franky-sim 1.0.4's own counters: the id of the next state to send, and of the state the command answered
        lag = server._FrankaServer__message_id - 1 - server._FrankaRobotServer__current_control_command.message_id
        self.rows.append((float(data.time), *(float(data.qpos[a]) for a in self._qpos), normal,
                          *(float(x) for x in data.site_xpos[self._site]), float(lag)))

    def save(self, path: Path) -> None:
        table = np.array(self.rows, dtype=float).reshape(-1, 13)
        np.savez(path, time=table[:, 0], q=table[:, 1:8], normal_force=table[:, 8], tool=table[:, 9:12],
                 command_lag=table[:, 12])


def serve(scene: Scene, force_log: Path | None) -> None:
    """Run franky-sim with ``scene`` until SIGTERM or SIGINT; print ``READY <host>``; save the steps' record."""
    try:
        from franky_sim import SimulationServer
        from franky_sim.franka_robot_server import ControlMode
        from franky_sim.mujoco_simulator import MujocoSimulator
    except ImportError:
        raise SimulationError("franky-sim is not installed: pip install -e \".[franka]\" (or pip install franky-sim)") from None
    stop = {"now": False}

    def handler(signum, frame):
        stop["now"] = True

    signal.signal(signal.SIGTERM, handler)
    signal.signal(signal.SIGINT, handler)
    with _simulator_class(MujocoSimulator, scene.substeps)() as sim:
        kwargs = {} if scene.initial_q is None else {"initial_q": scene.initial_q}
        sim.add_robot(**kwargs)
        _add_scene(sim, scene)
        recorder = _Recorder(sim)
        sim.register_post_step_callback(recorder)
        with SimulationServer(sim) as server:
            print(f"READY {sim.robots[0].hostname}", flush=True)
            robot_server = server.robot_servers[0]
            next_tick = time.perf_counter()
            while not stop["now"]:
                if scene.lockstep:
                    _await_command(robot_server, ControlMode.IDLE)
                # paced here rather than by run_once, whose sleep would add the wait to each tick
                server.run_once(realtime=False)
                next_tick += TICK
                delay = next_tick - time.perf_counter()
                if delay > 0.0:
                    time.sleep(delay)
                else:  # behind the wall clock: go on from now, as franky-sim does, without a burst to catch up
                    next_tick = time.perf_counter()
    if force_log is not None:
        recorder.save(force_log)


def _simulator_class(base: type, substeps: int) -> type:
    """franky-sim's MujocoSimulator with each tick integrated in ``substeps`` MuJoCo steps, the command held."""
    import mujoco

    if substeps == 1:
        return base

    class Substepped(base):
        def _start(self) -> None:
            super()._start()  # its 1 ms warm-up, then the finer step
            self.model.opt.timestep = TICK / substeps

        def _step(self) -> None:
            mujoco.mj_step(self.model, self.data, nstep=substeps)

    return Substepped


def _await_command(robot_server, idle) -> None:
    """During a motion, wait (up to COMMAND_TIMEOUT) until the client's command is on franky-sim's UDP socket.

    franky-sim 1.0.4 keeps its socket and control mode private; in its control mode ``idle``, no command is
    awaited.
    """
    sock = robot_server._FrankaServer__udp_socket
    if sock is None or robot_server._FrankaRobotServer__control_mode == idle:
        return
    select.select([sock], [], [], COMMAND_TIMEOUT)


class SimulatedArm:
    """franky-sim with a scene, in a process of its own: ``with SimulatedArm(scene, log) as arm: arm.host``."""

    def __init__(self, scene: Scene, force_log: str | Path | None = None):
        self.scene = scene
        self.force_log = None if force_log is None else Path(force_log)
        self.process: subprocess.Popen | None = None
        self.host: str | None = None

    def start(self) -> "SimulatedArm":
        command = [sys.executable, "-m", __name__, "--scene", self.scene.to_json()]
        if self.force_log is not None:
            command += ["--force-log", str(self.force_log)]
        self.process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        ready, _, _ = select.select([self.process.stdout], [], [], START_TIMEOUT)
        line = self.process.stdout.readline() if ready else ""
        if not line.startswith("READY "):
            self.process.kill()
            error = self.process.stderr.read().strip().splitlines()
            raise SimulationError(f"franky-sim did not start: {error[-1] if error else 'no answer in time'}")
        self.host = line.split()[1]
        return self

    def stop(self) -> None:
        """Stop the server (SIGTERM: it saves its record) and wait for it."""
        if self.process is not None and self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
            try:
                self.process.wait(timeout=60)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()

    def kill(self) -> None:
        """Kill the server at once, as a cut cable or a crashed controller would end it (no record)."""
        if self.process is not None and self.process.poll() is None:
            os.kill(self.process.pid, signal.SIGKILL)
            self.process.wait()

    def __enter__(self) -> "SimulatedArm":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


def forces_at(record: dict, q: np.ndarray) -> np.ndarray:
    """The simulator's normal force at each row of logged joint positions ``q`` (N, 7), NaN where no step matches.

    The server sends each step's positions as 32-bit floats, so a logged row equals one recorded step
    rounded to float32 exactly.
    """
    steps = {row.tobytes(): k for k, row in enumerate(np.ascontiguousarray(record["q"], dtype=np.float32))}
    index = np.array([steps.get(np.ascontiguousarray(row, dtype=np.float32).tobytes(), -1) for row in q])
    force = np.where(index >= 0, record["normal_force"][np.maximum(index, 0)], np.nan)
    return force


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m toppra_contact.drivers.franky_sim",
                                     description="franky-sim with a table and a tool ball (a Scene as JSON)")
    parser.add_argument("--scene", required=True, help="the Scene as JSON")
    parser.add_argument("--force-log", type=Path, help="write the steps' record (.npz) here on exit")
    args = parser.parse_args(argv)
    try:
        serve(Scene.from_json(args.scene), args.force_log)
    except SimulationError as exc:
        print(f"franky-sim: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
