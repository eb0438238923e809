"""Rigid-body model on pinocchio, tau = M(q) a + C(q, v) v + g(q) = Y(q, v, a) pi; one Data
reused, uncontrolled joints locked (inertia merged into the parent), continuous ones revolute
(docs/math.md, Conventions)."""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from . import urdf_edit
from .errors import ModelError
from .robots import ROBOTS, resolve_robot

_ACTUATED_NQ1 = ("JointModelR", "JointModelP")  # revolute / prismatic, any axis
_INV_SQRT8 = 1.0 / np.sqrt(8.0)


@dataclass(frozen=True)
class JointLimits:
    """Per controlled joint: position [rad or m], velocity [rad/s], effort [N m or N]."""

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


class RobotModel:
    """Dynamics of the controlled joints; see module docstring. Not thread safe (one Data)."""

    def __init__(self, urdf_xml: str, urdf_path: str, joints=None, limits: dict | None = None):
        self.continuous_joints: tuple[str, ...] = ()
        if "continuous" in urdf_xml:  # (else the text as given: recordings keep it)
            root = urdf_edit.parse(urdf_xml)
            self.continuous_joints = tuple(urdf_edit.continuous_as_revolute(root))
            if self.continuous_joints:
                urdf_xml = urdf_edit.to_string(root)
        self.urdf_xml = urdf_xml
        self.urdf_path = urdf_path
        full = _build(urdf_xml, urdf_path)
        self.joint_names = _controlled_joints(full, joints, urdf_path)
        locked = [full.getJointId(n) for n in full.names[1:] if n not in self.joint_names]
        q_ref = np.clip(pin.neutral(full), full.lowerPositionLimit, full.upperPositionLimit)
        self.model = pin.buildReducedModel(full, locked, q_ref) if locked else full
        self.data = self.model.createData()
        self.n = self.model.nv
        self._lower = np.tril_indices(self.n, -1)
        self.limits = _limits(self.model, self.joint_names, limits or {}, urdf_path)
        self._limit_overrides = dict(limits or {})
        self.pi = self.parameters()

    # --- construction -------------------------------------------------------------------
    @classmethod
    def from_urdf(cls, path: str, joints=None, limits: dict | None = None,
                  xacro_args: dict | None = None) -> "RobotModel":
        """Load a URDF (a `.xacro` expanded with `xacro_args`) or a robot name of `ROBOTS`;
        `joints` the controlled ones (default: every revolute/prismatic), `limits` overrides
        {"lower"|"upper"|"velocity"|"effort": value}.

        Raises:
            ModelError: a missing or unloadable file or xacro, an unknown joint or limit kind, a
                missing limit, lower not below upper, or no joint to control."""
        path, default_joints = resolve_robot(path)
        if not os.path.isfile(path):
            raise ModelError(f"URDF file not found: {path} (or a robot name: "
                             f"{', '.join(ROBOTS)})")
        if path.endswith(".xacro"):
            xml = urdf_edit.expand_xacro(path, xacro_args or {})
        else:
            try:
                with open(path, encoding="utf-8") as f:
                    xml = f.read()
            except UnicodeDecodeError:
                raise ModelError(f"cannot load URDF {path}: not a text file (not UTF-8)") \
                    from None
        return cls(xml, path, joints if joints is not None else default_joints, limits)

    def _derived(self, root) -> "RobotModel":
        return RobotModel(urdf_edit.to_string(root), self.urdf_path, self.joint_names,
                          self._limit_overrides)

    def with_payload(self, mass: float, com=(0.0, 0.0, 0.0)) -> "RobotModel":
        """Copy with a point mass [kg] rigidly fixed at `com` [m] in the last joint's frame."""
        if not mass > 0.0:
            raise ModelError(f"payload mass must be > 0 kg, got {mass}")
        root = urdf_edit.parse(self.urdf_xml)
        urdf_edit.add_point_mass(urdf_edit.child_link(root, self.joint_names[-1]), float(mass),
                                 np.asarray(com, dtype=float))
        return self._derived(root)

    def with_inertia_scale(self, factor) -> "RobotModel":
        """Copy with mass and inertia of each moving link scaled (scalar or one per joint)."""
        factors = np.broadcast_to(np.asarray(factor, dtype=float), (self.n,))
        if np.any(factors <= 0.0):
            raise ModelError(f"inertia scale factors must be > 0, got {factors.tolist()}")
        root = urdf_edit.parse(self.urdf_xml)
        for name, f in zip(self.joint_names, factors):
            urdf_edit.scale_inertial(urdf_edit.child_link(root, name), float(f))
        return self._derived(root)

    # --- parameters ---------------------------------------------------------------------
    def parameters(self) -> np.ndarray:
        """pi: 10 inertial parameters per body (m, m c, I about the joint frame)."""
        return np.concatenate([self.model.inertias[i].toDynamicParameters()
                               for i in range(1, self.model.njoints)])

    def set_parameters(self, pi: np.ndarray) -> None:
        """Overwrite the bodies' inertias in place from pi (for estimated models)."""
        inertias, make = self.model.inertias, pin.Inertia.FromDynamicParameters  # (looked up
        for i in range(1, self.model.njoints):  # once: 2.8 instead of 4.8 us on the iiwa)
            inertias[i] = make(pi[10 * (i - 1):10 * i])

    def copy(self) -> "RobotModel":
        """Independent model and data with the same structure (e.g. to hold an estimate)."""
        other = object.__new__(RobotModel)
        other.__dict__.update(self.__dict__)
        other.model = pin.Model(self.model)
        other.data = other.model.createData()
        other.pi = self.pi.copy()
        return other

    # --- dynamics -----------------------------------------------------------------------
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q), symmetric positive definite."""
        M = pin.crba(self.model, self.data, q).copy()  # crba fills the upper triangle only
        M[self._lower] = M.T[self._lower]  # (index assignment: np.triu costs 10x more)
        return M

    def coriolis_matrix(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """C(q, v) with C v the Coriolis/centrifugal torque and Mdot - 2C skew symmetric."""
        return pin.computeCoriolisMatrix(self.model, self.data, q, v).copy()

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """g(q)."""
        return pin.computeGeneralizedGravity(self.model, self.data, q).copy()

    def inverse_dynamics(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """tau = M(q) a + C(q, v) v + g(q) (RNEA)."""
        return pin.rnea(self.model, self.data, q, v, a).copy()

    def regressor(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Y(q, v, a) with Y pi = M a + C v + g (n x 10 bodies)."""
        return pin.computeJointTorqueRegressor(self.model, self.data, q, v, a).copy()

    def slotine_li_regressor(self, q, v, v_r, a_r) -> np.ndarray:
        """Y(q, v, v_r, a_r) with Y pi = M(q) a_r + C(q, v) v_r + g(q): two regressor calls by
        polarisation (docs/math.md section 6)."""
        y = 2.0 * pin.computeJointTorqueRegressor(self.model, self.data, q,
                                                  (v + v_r) * _INV_SQRT8, a_r)
        y -= pin.computeJointTorqueRegressor(self.model, self.data, q, 0.5 * (v - v_r), a_r)
        return y

    def neutral(self) -> np.ndarray:
        """A configuration inside the position limits (zero where allowed)."""
        return np.clip(np.zeros(self.n), self.limits.lower, self.limits.upper)


def _build(urdf_xml: str, path: str) -> pin.Model:
    urdf_edit.parse(urdf_xml)  # clear message for malformed XML
    try:
        return pin.buildModelFromXML(urdf_xml)
    except (RuntimeError, ValueError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ModelError(f"cannot load URDF {path}: {first}") from None


def _controlled_joints(full: pin.Model, joints, path: str) -> tuple[str, ...]:
    names = list(full.names[1:])
    if joints is None:
        chosen = tuple(n for n in names
                       if full.joints[full.getJointId(n)].shortname().startswith(_ACTUATED_NQ1)
                       and full.joints[full.getJointId(n)].nq == 1)
        if not chosen:
            raise ModelError(f"{path}: no revolute or prismatic joint to control "
                             f"(joints: {names or 'none'})")
        return chosen
    unknown = [j for j in joints if j not in names]
    if unknown:
        raise ModelError(f"unknown joint(s) {unknown} in {path}; joints are {names}")
    if not joints:
        raise ModelError(f"{path}: no joint to control (`joints` is empty)")
    return tuple(n for n in names if n in set(joints))  # pinocchio (tree) order


def _limits(model: pin.Model, joints, overrides: dict, path: str) -> JointLimits:
    n = model.nv
    read = {"lower": model.lowerPositionLimit, "upper": model.upperPositionLimit,
            "velocity": model.velocityLimit, "effort": model.effortLimit}
    unknown = set(overrides) - set(read)
    if unknown:
        raise ModelError(f"unknown limit kind(s) {sorted(unknown)}; use {sorted(read)}")
    out = {}
    for kind, value in read.items():
        if kind in overrides and overrides[kind] is not None:
            value = np.broadcast_to(np.asarray(overrides[kind], dtype=float), (n,)).copy()
        value = np.array(value, dtype=float)
        bad = ~np.isfinite(value) | ((value <= 0.0) if kind in ("velocity", "effort") else False)
        if np.any(bad):
            missing = [joints[i] for i in np.flatnonzero(bad)]
            raise ModelError(f"{path}: no {kind} limit for joint(s) {missing}; give limits="
                             f"{{'{kind}': ...}}")
        out[kind] = value
    if np.any(out["lower"] >= out["upper"]):
        raise ModelError(f"{path}: lower position limit >= upper for some joint")
    return JointLimits(**out)
