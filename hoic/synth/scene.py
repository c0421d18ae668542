"""The synthetic capture's world, composed with MuJoCo's MjSpec editing API (no XML strings):
table (top at z = 0), background wall and floor, the demo object (free body from its object model
folder, attached), the 26-DoF hand of ``hoic/hand/hand.xml`` with a render-only skin, lights,
and the fixed RGBD camera with the capture's exact pinhole intrinsics.

Render groups: 0 = room (table, wall, floor), 1 = object visual mesh + hand skin; the physical
hand (group 2) and the object's convex collision parts (group 3) are simulated but never rendered.
The "human" drives the hand with stiffer PD gains than the tracking/imitation model (``gains``):
a human arm holds its pose against a 50 g object far better than the 50 N/m root spring of
hand.xml (which would sag about a centimetre per 50 g).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from hoic.camera import add_camera
from hoic.capture import Intrinsics
from hoic.hand import NUM_DOF, hand_bodies, hand_spec
from hoic.object.model import OBJECT_BODY, OBJECT_JOINT
from hoic.synth import skin as skin_mod

CAMERA = "rgbd"
OBJECT_PREFIX = "obj_"  # names of the attached object spec: obj_object, obj_object_root, ...
RENDER_GROUPS = (0, 1)
TABLE_HALF = (0.5, 0.4, 0.02)  # m; the table top is the plane z = 0
TABLE_CENTRE_Y = -0.1  # the person sits at -y, the camera faces them from +y


@dataclass(frozen=True)
class Appearance:
    """Colours (0-1 RGB) and lighting of one capture (varied per capture from its seed)."""

    hand_rgb: tuple[float, float, float]
    object_rgb: tuple[float, float, float]
    sleeve_rgb: tuple[float, float, float]
    table_rgb: tuple[float, float, float]
    wall_rgb: tuple[float, float, float]
    light_dir: tuple[float, float, float]
    texture_seed: int


@dataclass
class Scene:
    """Compiled world plus the ids the generator needs (looked up once)."""

    model: mujoco.MjModel
    object_body: int
    object_qpos: slice  # 7 entries of the object's free joint in qpos
    object_qvel: slice
    object_geoms: np.ndarray  # convex collision parts
    object_visual: int  # render geom (mask)
    hand_geoms: np.ndarray  # physical hand geoms (collision)
    hand_bodies: np.ndarray
    skin_geoms: np.ndarray  # render-only hand skin
    sleeve_geoms: np.ndarray  # dark, low-return surfaces (depth dropout)
    table_geom: int
    camera: int


def _wood_texture(rng: np.random.Generator, rgb, size: int = 256) -> np.ndarray:
    """(size, size, 3) uint8 wood-like grain: stretched low-frequency noise around ``rgb``."""
    y = np.linspace(0, 1, size)[:, None]
    x = np.linspace(0, 1, size)[None, :]
    grain = np.zeros((size, size))
    for k in range(1, 5):
        ph, amp = rng.uniform(0, 2 * np.pi, 2), 0.5**k
        grain += amp * np.sin(2 * np.pi * (6 * k * y + 0.8 * np.sin(2 * np.pi * (k * x + ph[0]))) + ph[1])
    grain += 0.15 * rng.standard_normal((size, size))
    shade = 1.0 + 0.12 * grain / np.abs(grain).max()
    return np.clip(np.asarray(rgb)[None, None, :] * shade[..., None] * 255, 0, 255).astype(np.uint8)


def _add_room(spec: mujoco.MjSpec, app: Appearance) -> None:
    rng = np.random.default_rng(app.texture_seed)
    tex = spec.add_texture(
        name="wood", type=mujoco.mjtTexture.mjTEXTURE_2D, width=256, height=256, nchannel=3
    )
    tex.data = _wood_texture(rng, app.table_rgb).tobytes()
    mat = spec.add_material(name="table", specular=0.2, shininess=0.3, texrepeat=[2, 2], texuniform=True)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "wood"
    wb = spec.worldbody
    wb.add_geom(
        name="table",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=list(TABLE_HALF),
        pos=[0, TABLE_CENTRE_Y, -TABLE_HALF[2]],
        material="table",
        group=0,
        contype=1,
        conaffinity=1,
        friction=[0.8, 0.005, 0.0001],
        condim=3,
    )
    wall = wb.add_geom(
        name="wall",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[3, 0.01, 2],
        pos=[0, -1.3, 0],
        group=0,
        contype=0,
        conaffinity=0,
    )
    wall.rgba = [*app.wall_rgb, 1]
    floor = wb.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[3, 3, 0.1],
        pos=[0, 0, -0.75],
        group=0,
        contype=0,
        conaffinity=0,
    )
    floor.rgba = [0.45, 0.42, 0.40, 1]
    d = np.asarray(app.light_dir, float)
    d /= np.linalg.norm(d)
    wb.add_light(
        name="key",
        type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
        dir=d,
        pos=-d * 2,
        diffuse=[0.75, 0.74, 0.70],
        specular=[0.25, 0.25, 0.25],
        castshadow=True,
    )
    wb.add_light(
        name="fill",
        type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
        dir=[0.3, -0.6, -0.5],
        pos=[-0.6, 1.2, 1.0],
        diffuse=[0.35, 0.35, 0.37],
        specular=[0, 0, 0],
        castshadow=False,
    )
    spec.visual.headlight.ambient = [0.32, 0.32, 0.32]
    spec.visual.headlight.diffuse = [0.12, 0.12, 0.12]
    spec.visual.headlight.specular = [0.0, 0.0, 0.0]


def _set_gains(spec: mujoco.MjSpec, gains: dict) -> None:
    """Position-actuator gains (kp, kv, force limit) per group: root slides, root rotation, fingers."""
    for act in spec.actuators:
        grp = (
            "root"
            if act.name in ("root_x", "root_y", "root_z")
            else "rot"
            if act.name.startswith("root_rot")
            else "finger"
        )
        kp, kv, lim = gains[f"{grp}_kp"], gains[f"{grp}_kv"], gains[f"{grp}_force"]
        act.gainprm[0] = kp
        act.biasprm[:3] = [0.0, -kp, -kv]
        act.forcerange = [-lim, lim]


def build_scene(object_dir: str | Path, intr: Intrinsics, app: Appearance, gains: dict, skin: dict) -> Scene:
    """Compose and compile the world.

    Args:
        object_dir: folder written by ``hoic.object.model.write_object_model`` (object.xml).
        intr: the camera (``world_from_camera`` required).
        app: colours and light.
        gains: ``{root,rot,finger}_{kp,kv,force}`` of the synthetic human's PD actuators.
        skin: keyword arguments of ``skin.add_skin`` (radius_mm, tip_mm, knuckle_mm, forearm_mm).
    """
    spec = hand_spec()
    spec.modelname = "hoic_synth"
    spec.visual.global_.offwidth = max(intr.width, 640)
    spec.visual.global_.offheight = max(intr.height, 480)
    spec.visual.quality.shadowsize = 2048
    spec.visual.quality.offsamples = 4
    spec.visual.map.znear = 0.01  # x extent; the camera sees objects from ~0.3 m
    _set_gains(spec, gains)
    skin_names, sleeve_names = skin_mod.add_skin(spec, [*app.hand_rgb, 1.0], [*app.sleeve_rgb, 1.0], **skin)
    _add_room(spec, app)

    obj = mujoco.MjSpec.from_file(str(Path(object_dir) / "object.xml"))
    for g in obj.geoms:
        if g.group == 1:  # the visual mesh
            g.rgba = [*app.object_rgb, 1.0]
            g.material = ""
    spec.attach(obj, prefix=OBJECT_PREFIX, frame=spec.worldbody.add_frame(name="object_frame"))
    # mottled surface: a cube texture (MuJoCo maps it without texture coordinates) with a
    # fraction of darker texels, a few millimetres each, times the object's colour
    trng = np.random.default_rng(app.texture_seed + 1)
    spec.add_texture(
        name="object_grain",
        type=mujoco.mjtTexture.mjTEXTURE_CUBE,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_FLAT,
        width=48,
        height=48,
        rgb1=[1.0, 1.0, 1.0],
        rgb2=[1.0, 1.0, 1.0],
        mark=mujoco.mjtMark.mjMARK_RANDOM,
        random=float(trng.uniform(0.15, 0.35)),
        markrgb=[float(trng.uniform(0.78, 0.9))] * 3,
    )
    obj_mat = spec.add_material(
        name="object_surface",
        specular=float(trng.uniform(0.2, 0.45)),
        shininess=float(trng.uniform(0.3, 0.6)),
    )
    obj_mat.rgba = [1, 1, 1, 1]
    obj_mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "object_grain"
    for g in spec.geoms:
        if g.parent.name == OBJECT_PREFIX + OBJECT_BODY and g.group == 1:
            g.material = "object_surface"

    add_camera(spec, intr, CAMERA)

    m = spec.compile()
    jid = m.joint(OBJECT_PREFIX + OBJECT_JOINT).id
    qa, va = int(m.jnt_qposadr[jid]), int(m.jnt_dofadr[jid])
    if qa != NUM_DOF + 1:
        raise RuntimeError("the hand's joints must come first in the synthetic scene's qpos")
    body = m.body(OBJECT_PREFIX + OBJECT_BODY).id
    geoms = np.flatnonzero(m.geom_bodyid == body)
    hand_body_ids = np.array(hand_bodies(m))
    hand_geoms = np.array(
        [g for g in range(m.ngeom) if m.geom_bodyid[g] in hand_body_ids and m.geom_contype[g] != 0]
    )
    return Scene(
        model=m,
        object_body=body,
        object_qpos=slice(qa, qa + 7),
        object_qvel=slice(va, va + 6),
        object_geoms=np.array([g for g in geoms if m.geom_contype[g] != 0]),
        object_visual=int(next(g for g in geoms if m.geom_group[g] == 1)),
        hand_geoms=hand_geoms,
        hand_bodies=hand_body_ids,
        skin_geoms=np.array([m.geom(n).id for n in skin_names], dtype=int),
        sleeve_geoms=np.array([m.geom(n).id for n in sleeve_names], dtype=int),
        table_geom=m.geom("table").id,
        camera=m.camera(CAMERA).id,
    )
