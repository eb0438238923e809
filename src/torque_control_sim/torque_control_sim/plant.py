"""The simulated arm: PyBullet, torque controlled, tau_applied = clip(tau, -tau_max, tau_max),
M a + C v + g = tau_applied + tau_f + tau_ext by semi-implicit Euler (docs/math.md section 15)."""

from __future__ import annotations

import os
import tempfile
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin

from . import _quiet_pybullet  # noqa: F401  (first: silences the import banner)
import pybullet as p  # noqa: E402

from torque_control import urdf_edit
from torque_control.errors import TorqueControlError

from . import pybullet_urdf

GRAVITY = -9.81  # [m/s^2] along world z
_NO_VELOCITY_CLAMP = 1e6  # [rad/s]
# Relative agreement of the plant's and the model's inverse dynamics that `check_agreement`
# asks for: 1e-14 to 4e-15 N m on the project's arms (docs/claims.md), rounding only.
AGREEMENT = 1e-9


class PyBulletPlant:
    """One PyBullet physics client (DIRECT, or GUI) holding the truth model's robot."""

    def __init__(self, truth_model, dt: float = 1e-3, torque_limits=None, friction=None,
                 disturbance=None, gui: bool = False, mesh_search_paths=(), noise=None):
        """Raises TorqueControlError: dt or a torque limit not > 0, no physics client, a URDF
        PyBullet refuses, or its inverse dynamics not the model's. `notes`: the load's remarks.
        `noise` (`effects.MeasurementNoise`): on the state `state()` gives, not on the physics."""
        if not dt > 0.0:
            raise TorqueControlError(f"plant time step must be > 0 s, got {dt}")
        self.model = truth_model
        self.n = truth_model.n
        self.dt = float(dt)
        limits = truth_model.limits.effort if torque_limits is None else torque_limits
        self.torque_limits = np.broadcast_to(np.asarray(limits, dtype=float), (self.n,)).copy()
        if np.any(~(self.torque_limits > 0.0)):
            raise TorqueControlError(f"torque limits must be > 0 N m, got {self.torque_limits}")
        self.friction = friction
        self.disturbance = disturbance
        self.noise = noise
        self.client = p.connect(p.GUI if gui else p.DIRECT)
        if self.client < 0:
            raise TorqueControlError("cannot start a PyBullet physics client")
        self.notes: list[str] = []
        try:
            self.body, self.joint_indices = self._load(truth_model, gui, mesh_search_paths)
            self.check_agreement()
        except Exception:
            self.close()
            raise
        self.applied_torque = np.zeros(self.n)
        self.unmodelled_torque = np.zeros(self.n)
        self.reset(truth_model.neutral(), np.zeros(self.n))

    # --- setup --------------------------------------------------------------------------
    def _load(self, model, gui: bool, mesh_search_paths):
        c = self.client
        p.setGravity(0.0, 0.0, GRAVITY, physicsClientId=c)
        p.setPhysicsEngineParameter(fixedTimeStep=self.dt, numSubSteps=0, physicsClientId=c)
        root = urdf_edit.parse(model.urdf_xml)
        _fix_uncontrolled_joints(root, model.joint_names)
        urdf_dir = os.path.dirname(os.path.abspath(model.urdf_path))
        self.notes += pybullet_urdf.prepare(root, urdf_dir, gui, mesh_search_paths)
        fd, path = tempfile.mkstemp(suffix=".urdf", prefix="torque_control_plant_")
        os.close(fd)
        said: list[str] = []
        try:
            with open(path, "w", encoding="utf-8") as f:
                f.write(urdf_edit.to_string(root))
            with pybullet_urdf.captured_output(said):
                body = p.loadURDF(path, useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE,
                                  physicsClientId=c)
        except p.error as exc:
            raise TorqueControlError(
                f"PyBullet cannot load {model.urdf_path} ({exc}): "
                + " ".join(line for line in said if "b3Warning[" not in line
                           and "b3Error[" not in line)[:500]) from None
        finally:
            os.remove(path)
        by_name = {}
        for j in range(p.getNumJoints(body, physicsClientId=c)):
            info = p.getJointInfo(body, j, physicsClientId=c)
            by_name[info[1].decode()] = j
            # The truth is the rigid-body model: no joint damping, no link damping, and no
            # clamp of the joint velocity (Bullet's default clamp is 100 rad/s).
            # (Two calls: combined with the damping arguments, pybullet 3.2.7 leaves a
            # velocity-proportional torque in the dynamics.)
            p.changeDynamics(body, j, jointDamping=0.0, linearDamping=0.0, angularDamping=0.0,
                             physicsClientId=c)
            p.changeDynamics(body, j, maxJointVelocity=_NO_VELOCITY_CLAMP, physicsClientId=c)
        p.changeDynamics(body, -1, linearDamping=0.0, angularDamping=0.0, physicsClientId=c)
        indices = [by_name[name] for name in model.joint_names]
        # Default velocity motors would hold the joints: disable them for torque control.
        p.setJointMotorControlArray(body, indices, p.VELOCITY_CONTROL, forces=[0.0] * self.n,
                                    physicsClientId=c)
        return body, indices

    def close(self) -> None:
        if self.client is not None and p.isConnected(self.client):
            p.disconnect(self.client)
        self.client = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:  # interpreter shutdown: pybullet may be gone already
            pass

    # --- simulation ---------------------------------------------------------------------
    @property
    def time(self) -> float:
        """t [s] since the last reset (step count times dt, so it has no rounding drift)."""
        return self._steps * self.dt

    def reset(self, q0, v0=None) -> None:
        """Put the arm at q0 [rad], v0 [rad/s] and the clock at t = 0."""
        q0 = self._vector(q0, "q0")
        v0 = np.zeros(self.n) if v0 is None else self._vector(v0, "v0")
        for j, qi, vi in zip(self.joint_indices, q0, v0):
            p.resetJointState(self.body, j, float(qi), float(vi), physicsClientId=self.client)
        self._steps = 0
        self.applied_torque = np.zeros(self.n)
        self.unmodelled_torque = np.zeros(self.n)
        if self.noise is not None:
            self.noise.reset()
        self._read()

    def state(self) -> tuple[float, np.ndarray, np.ndarray]:
        """(t [s], q [rad], v [rad/s]) as measured (with the noise, drawn once a step)."""
        return self.time, self._q_measured.copy(), self._v_measured.copy()

    def step(self, tau) -> None:
        """Apply the actuator torque tau [N m] (clipped to the limits) for one dt."""
        tau = self._vector(tau, "torque command")
        self.applied_torque = np.clip(tau, -self.torque_limits, self.torque_limits)
        extra = np.zeros(self.n)
        if self.friction is not None:
            extra += self.friction.torque(self._v)
        if self.disturbance is not None:
            extra += self.disturbance.torque(self.time)
        self.unmodelled_torque = extra
        p.setJointMotorControlArray(self.body, self.joint_indices, p.TORQUE_CONTROL,
                                    forces=(self.applied_torque + extra).tolist(),
                                    physicsClientId=self.client)
        p.stepSimulation(physicsClientId=self.client)
        self._steps += 1
        self._read()

    def inverse_dynamics(self, q, v, a) -> np.ndarray:
        """PyBullet's tau = M(q) a + C(q, v) v + g(q) (to check it against pinocchio)."""
        tau = p.calculateInverseDynamics(self.body, list(map(float, q)), list(map(float, v)),
                                         list(map(float, a)), physicsClientId=self.client)
        return np.array(tau)

    def check_agreement(self, states: int = 5, seed: int = 0) -> float:
        """max |tau_pybullet - tau_model| [N m] at `states` random states; raises
        TorqueControlError naming the joint above AGREEMENT max(1, |tau|) (docs/math.md 15)."""
        rng = np.random.default_rng(seed)
        limits = self.model.limits
        worst = 0.0
        for _ in range(states):
            q = rng.uniform(limits.lower, limits.upper)
            v = rng.uniform(-1.0, 1.0, self.n) * np.minimum(limits.velocity, 10.0)
            a = rng.uniform(-10.0, 10.0, self.n)
            expected = self.model.inverse_dynamics(q, v, a)
            error = np.abs(self.inverse_dynamics(q, v, a) - expected)
            worst = max(worst, float(error.max()))
            j = int(np.argmax(error))
            if error[j] > AGREEMENT * max(1.0, float(np.max(np.abs(expected)))):
                raise TorqueControlError(
                    f"the plant (PyBullet) and the model (pinocchio) disagree on "
                    f"{self.model.urdf_path}: inverse dynamics differs by {error[j]:.3g} N m "
                    f"at joint {self.model.joint_names[j]!r} (|tau| up to "
                    f"{np.max(np.abs(expected)):.3g} N m); the URDF holds something one of "
                    "them reads otherwise")
        return worst

    def _read(self) -> None:
        states = p.getJointStates(self.body, self.joint_indices, physicsClientId=self.client)
        self._q = np.array([s[0] for s in states])
        self._v = np.array([s[1] for s in states])
        self._q_measured, self._v_measured = (
            (self._q, self._v) if self.noise is None else self.noise.measure(self._q, self._v))

    def _vector(self, x, what: str) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if x.shape != (self.n,) or not np.all(np.isfinite(x)):
            raise TorqueControlError(f"plant {what} must be {self.n} finite values at "
                                     f"t = {self.time:.3f} s, got "
                                     f"{np.array2string(x, precision=4, max_line_width=10**6)}")
        return x


def _fix_uncontrolled_joints(root: ET.Element, controlled) -> None:
    """Every uncontrolled movable joint fixed at clip(0, lower, upper), the reduced model's."""
    for joint in root.iter("joint"):
        kind = joint.get("type")
        if joint.get("name") in controlled or kind not in ("revolute", "continuous",
                                                          "prismatic"):
            continue
        limit = joint.find("limit")
        q_lock = 0.0
        if kind != "continuous" and limit is not None:
            q_lock = float(np.clip(0.0, float(limit.get("lower", 0.0)),
                                   float(limit.get("upper", 0.0))))
        origin = joint.find("origin")
        if origin is None:
            origin = ET.SubElement(joint, "origin")
        xyz = np.array([float(x) for x in origin.get("xyz", "0 0 0").split()])
        rot = pin.rpy.rpyToMatrix(*[float(x) for x in origin.get("rpy", "0 0 0").split()])
        axis_el = joint.find("axis")
        axis = np.array([float(x) for x in (axis_el.get("xyz", "1 0 0") if axis_el is not None
                                            else "1 0 0").split()])
        axis /= np.linalg.norm(axis)
        if kind == "prismatic":
            xyz = xyz + rot @ axis * q_lock
        else:
            rot = rot @ pin.exp3(axis * q_lock)
        origin.set("xyz", " ".join(repr(float(x)) for x in xyz))
        origin.set("rpy", " ".join(repr(float(x)) for x in pin.rpy.matrixToRpy(rot)))
        joint.set("type", "fixed")
        for child in ("mimic", "limit", "axis", "dynamics"):
            for el in joint.findall(child):
                joint.remove(el)
