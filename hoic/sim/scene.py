"""The simulated scene (Sec. 3, 4.1): the 26-DoF hand, one free object and an optional table,
composed with MuJoCo's model editing API (``MjSpec.attach``), plus the ids the env needs.

Scene layout (qpos 34 = hand 27 + object 7; qvel 32 = hand 26 + object 6):

* hand: ``hoic/hand/hand.xml`` as is (position actuators = the PD controller of Eq. 3,
  gravcomp on every hand body, 450 Hz, implicitfast);
* object: the object MJCF of ``hoic.object.model`` attached at the world origin with the prefix
  ``object/`` (free joint ``object/object_root``, body ``object/object``);
* table: a horizontal plane whose top is at ``table_height`` (world z), collision bit 1 like the
  object, friction 1 (one mu everywhere, CONTRIBUTING.md), or none.

Read-out sensors (``add_readout_sensors``): what the env reads of a new state - hand body frames
and velocities, fingertips, the object's frame, centre of mass and velocity, and the object's
contacts with each hand body and the table - is MuJoCo sensor data, so that ``mujoco.rollout``
returns it with the states and no Python touches an env per step (``hoic.sim.batch``).

``SceneIndex`` looks every name up once; later code works with its integer arrays only.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import mujoco
import numpy as np

from hoic import hand
from hoic.object.model import OBJECT_BODY, OBJECT_JOINT

OBJECT_PREFIX = "object/"
TABLE_GEOM = "table"
HAND_NQ, HAND_NV = 27, 26
# geom classes in SceneIndex.geom_class
OTHER, HAND, OBJECT = 0, 1, 2


class SceneError(ValueError):
    """The object model cannot be composed into a scene (the message names the file)."""


# contact sensor slots: the deepest contacts of each hand body with the object, and of the table
CONTACT_SLOTS_PER_BODY = 4
CONTACT_SLOTS_TABLE = 16
# fields of a contact sensor slot (mjtConDataField order): found, dist, pos (3), normal (3)
_CONTACT_FIELDS = ("mjCONDATA_FOUND", "mjCONDATA_DIST", "mjCONDATA_POS", "mjCONDATA_NORMAL")
CONTACT_SLOT_SIZE = 8
_REDUCE_MINDIST = 1  # the contact sensor's reduce="mindist": slots hold the deepest contacts

CONTACT_SOLREF = (0.005, 1.0)  # time constant (>= 2 physics steps at 450 Hz), damping ratio
CONTACT_SOLIMP = (0.95, 0.99, 0.001, 0.5, 2.0)


def build_scene(
    object_xml: str | os.PathLike, table_height: float | None = 0.0, readout: bool = True
) -> mujoco.MjModel:
    """Compile hand + object (+ table) into one model.

    Args:
        object_xml: object MJCF written by ``hoic.object.model.write_object_model``.
        table_height: world z of the table top (m), or None for no table.
        readout: with the read-out sensors (``add_readout_sensors``); False gives the same
            physics without them (the batched stepper's substeps: sensors are read once per
            policy step, not at every substep).
    """
    path = Path(object_xml)
    if not path.is_file():
        raise SceneError(f"{path}: object model not found")
    spec = hand.hand_spec()
    try:
        obj = mujoco.MjSpec.from_file(str(path))
    except Exception as e:  # MuJoCo's parser error names the line
        raise SceneError(f"{path}: not a loadable MJCF ({e})") from None
    if obj.body(OBJECT_BODY) is None:
        raise SceneError(f"{path}: has no body named {OBJECT_BODY!r}")
    spec.attach(obj, prefix=OBJECT_PREFIX, frame=spec.worldbody.add_frame())
    has_table = table_height is not None
    if has_table:
        spec.worldbody.add_geom(
            name=TABLE_GEOM,
            type=mujoco.mjtGeom.mjGEOM_PLANE,
            size=[2.0, 2.0, 0.01],
            pos=[0.0, 0.0, float(table_height)],
            contype=1,
            conaffinity=1,
            condim=3,
            friction=[1.0, 0.005, 0.0001],
            rgba=[0.6, 0.6, 0.6, 1.0],
        )
    if readout:
        add_readout_sensors(spec, has_table)
    try:
        model = spec.compile()
    except Exception as e:
        raise SceneError(f"{path}: scene does not compile ({e})") from None
    # contacts as stiff as the synthetic world's (config synth.contact): MuJoCo's default
    # (solref 0.02) lets a gripping finger sink millimetres into the object, which the
    # penetration metric counts against the refined motion
    model.geom_solref[:] = CONTACT_SOLREF
    model.geom_solimp[:] = CONTACT_SOLIMP
    if model.nq != HAND_NQ + 7 or model.nv != HAND_NV + 6:
        raise SceneError(f"{path}: the object must be exactly one free body (scene has nq={model.nq})")
    return model


def add_readout_sensors(spec: mujoco.MjSpec, has_table: bool) -> None:
    """The sensors ``Readout`` decodes, in its block order (names ``readout/<block>/<i>``):
    hand body (palm + phalanges, ``HandKinematics`` order) positions, rotation matrices, angular
    and linear velocities of the body frame; fingertip positions; the object's frame position and
    rotation, centre of mass, angular velocity and velocity of the centre of mass; one contact
    sensor per hand body (side 1) with the object (side 2: the normal points into the object),
    then the table's, each keeping its deepest contacts."""
    S, O = mujoco.mjtSensor, mujoco.mjtObj
    bodies = hand.kinematics().body_names
    obj = OBJECT_PREFIX + OBJECT_BODY

    def add(block, i, type_, objtype, objname, **kw):
        spec.add_sensor(name=f"readout/{block}/{i}", type=type_, objtype=objtype, objname=objname, **kw)

    # a rotation is its three axis sensors (the columns of xmat, exact), 9 values per body
    axes = (S.mjSENS_FRAMEXAXIS, S.mjSENS_FRAMEYAXIS, S.mjSENS_FRAMEZAXIS)
    for i, b in enumerate(bodies):
        add("body_pos", i, S.mjSENS_FRAMEPOS, O.mjOBJ_XBODY, b)
    for i, b in enumerate(bodies):
        for a, type_ in zip("xyz", axes, strict=True):
            add("body_rot", f"{i}{a}", type_, O.mjOBJ_XBODY, b)
    for block, type_ in (("body_angvel", S.mjSENS_FRAMEANGVEL), ("body_linvel", S.mjSENS_FRAMELINVEL)):
        for i, b in enumerate(bodies):
            add(block, i, type_, O.mjOBJ_XBODY, b)
    for i, site in enumerate(hand.FINGERTIP_SITES):
        add("tip_pos", i, S.mjSENS_FRAMEPOS, O.mjOBJ_SITE, site)
    add("object_pos", 0, S.mjSENS_FRAMEPOS, O.mjOBJ_XBODY, obj)
    for a, type_ in zip("xyz", axes, strict=True):
        add("object_rot", a, type_, O.mjOBJ_XBODY, obj)
    add("object_com", 0, S.mjSENS_FRAMEPOS, O.mjOBJ_BODY, obj)  # mjOBJ_BODY: the inertial frame
    add("object_angvel", 0, S.mjSENS_FRAMEANGVEL, O.mjOBJ_BODY, obj)
    add("object_linvel", 0, S.mjSENS_FRAMELINVEL, O.mjOBJ_BODY, obj)
    fields = sum(1 << int(getattr(mujoco.mjtConDataField, f)) for f in _CONTACT_FIELDS)
    for i, b in enumerate(bodies):
        add(
            "contact",
            i,
            S.mjSENS_CONTACT,
            O.mjOBJ_BODY,
            b,
            reftype=O.mjOBJ_BODY,
            refname=obj,
            intprm=[fields, _REDUCE_MINDIST, CONTACT_SLOTS_PER_BODY],
        )
    if has_table:
        add(
            "contact",
            len(bodies),
            S.mjSENS_CONTACT,
            O.mjOBJ_GEOM,
            TABLE_GEOM,
            reftype=O.mjOBJ_BODY,
            refname=obj,
            intprm=[fields, _REDUCE_MINDIST, CONTACT_SLOTS_TABLE],
        )


@dataclass(frozen=True)
class Readout:
    """Where ``add_readout_sensors``' blocks lie in ``sensordata``: name -> (start, stop).
    ``contact`` holds ``num_contact_slots`` slots of ``CONTACT_SLOT_SIZE`` values; slot j belongs
    to hand body ``contact_body[j]`` (-1: the table)."""

    blocks: dict[str, tuple[int, int]]
    contact_body: np.ndarray

    @property
    def num_contact_slots(self) -> int:
        return len(self.contact_body)

    @cached_property  # derived once: the decoder reads it every step
    def first_slots(self) -> np.ndarray:
        """(sensors,) the first slot of each contact sensor."""
        return np.flatnonzero(np.r_[True, self.contact_body[1:] != self.contact_body[:-1]])

    @cached_property
    def slots_per_sensor(self) -> np.ndarray:
        """(sensors,) slots of each contact sensor."""
        return np.diff(np.r_[self.first_slots, len(self.contact_body)])

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> Readout:
        blocks: dict[str, list[int]] = {}
        owner = []
        for s in range(model.nsensor):
            name = model.sensor(s).name
            if not name.startswith("readout/"):
                continue
            block = name.split("/")[1]
            a, n = int(model.sensor_adr[s]), int(model.sensor_dim[s])
            span = blocks.setdefault(block, [a, a])
            if span[1] != a:
                raise SceneError(f"read-out sensor {name} is not contiguous with its block")
            span[1] = a + n
            if block == "contact":
                body = -1 if model.sensor_objtype[s] == mujoco.mjtObj.mjOBJ_GEOM else int(name.split("/")[2])
                owner += [body] * (n // CONTACT_SLOT_SIZE)
        missing = {"body_pos", "tip_pos", "object_pos", "contact"} - set(blocks)
        if missing:
            raise SceneError(f"scene lacks the read-out sensors {sorted(missing)} (build_scene adds them)")
        return cls({k: (v[0], v[1]) for k, v in blocks.items()}, np.asarray(owner, np.int64))


@dataclass(frozen=True)
class SceneIndex:
    """Integer ids of the scene, looked up once by name.

    Attributes:
        hand_bodies: (16,) body ids of palm + 15 phalanges, ``hoic.hand.HandKinematics`` order.
        tip_sites: (5,) fingertip site ids (``hoic.hand.FINGERTIP_SITES``).
        object_body: body id of the object.
        palm_body: body id of the palm (hand root).
        geom_class: (ngeom,) OTHER / HAND / OBJECT per geom.
        geom_hand_body: (ngeom,) index into ``hand_bodies`` of a hand geom's body, -1 otherwise.
        object_qpos, object_qvel: first qpos / qvel address of the object's free joint.
        mass: object mass (kg); com_local: (3,) centre of mass in the object frame;
        inertia_local: (3, 3) inertia about the centre of mass in the object frame.
        n_substeps: physics steps per policy step.
        readout: the read-out sensors' layout in ``sensordata``.
    """

    hand_bodies: np.ndarray
    tip_sites: np.ndarray
    object_body: int
    palm_body: int
    geom_class: np.ndarray
    geom_hand_body: np.ndarray
    object_qpos: int
    object_qvel: int
    mass: float
    com_local: np.ndarray
    inertia_local: np.ndarray
    n_substeps: int
    readout: Readout

    @classmethod
    def from_model(cls, model: mujoco.MjModel, fps: float) -> SceneIndex:
        """Look the scene's names up; ``fps`` is the reference (policy) rate."""
        kin = hand.kinematics()
        hand_bodies = np.array([model.body(n).id for n in kin.body_names])
        obj = model.body(OBJECT_PREFIX + OBJECT_BODY).id
        jnt = model.joint(OBJECT_PREFIX + OBJECT_JOINT).id
        local = {int(b): i for i, b in enumerate(hand_bodies)}
        geom_class = np.zeros(model.ngeom, np.int64)
        geom_hand_body = np.full(model.ngeom, -1, np.int64)
        for g in range(model.ngeom):
            b = int(model.geom_bodyid[g])
            if b in local:
                geom_class[g] = HAND
                geom_hand_body[g] = local[b]
            elif b == obj and (model.geom_contype[g] or model.geom_conaffinity[g]):
                geom_class[g] = OBJECT
        ratio = 1.0 / (fps * model.opt.timestep)
        n_sub = int(round(ratio))
        if n_sub < 1 or abs(ratio - n_sub) > 1e-6:
            raise SceneError(
                f"reference rate {fps} Hz is not a whole divisor of the physics rate "
                f"{1.0 / model.opt.timestep:.1f} Hz"
            )
        Rq = model.body_iquat[obj]
        R = _quat_mat(Rq)
        inertia = R @ np.diag(model.body_inertia[obj]) @ R.T
        return cls(
            hand_bodies=hand_bodies,
            tip_sites=np.array([model.site(s).id for s in hand.FINGERTIP_SITES]),
            object_body=obj,
            palm_body=model.body("palm").id,
            geom_class=geom_class,
            geom_hand_body=geom_hand_body,
            object_qpos=int(model.jnt_qposadr[jnt]),
            object_qvel=int(model.jnt_dofadr[jnt]),
            mass=float(model.body_mass[obj]),
            com_local=model.body_ipos[obj].copy(),
            inertia_local=inertia,
            n_substeps=n_sub,
            readout=Readout.from_model(model),
        )


def _quat_mat(q: np.ndarray) -> np.ndarray:
    m = np.empty(9)
    mujoco.mju_quat2Mat(m, np.asarray(q, float))
    return m.reshape(3, 3)
