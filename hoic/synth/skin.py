"""The rendered "skin" of the synthetic human hand: visual-only geoms that differ from the
tracking model by a few millimetres, so that tracking the rendered captures is not trivially exact.

The physical hand (``hoic/hand/hand.xml``, collision group 2) is what MuJoCo simulates; it is
hidden from the synthetic camera. On the same bodies this module adds render-only geoms
(group 1, no collision, no mass):

* every phalanx capsule, ``radius_mm`` thicker, the proximal one reaching ``knuckle_mm`` further
  into the palm and the distal one ``tip_mm`` longer (finger pulp);
* the palm as an ellipsoid plus a knuckle and a heel capsule (a rounded slab, not 4 boxes);
* a dark sleeve over the forearm stub behind the wrist (real trackers segment the arm off
  with a wristband; dark cloth also loses depth on real sensors, see ``sensor.py``).
"""

from __future__ import annotations

import mujoco
import numpy as np

from hoic.hand import FINGERS

SKIN_GROUP = 1
PHALANGES = ("proximal", "middle", "distal")


def _visual(body: mujoco.MjsBody, name: str, rgba, material: str, **geom) -> mujoco.MjsGeom:
    g = body.add_geom(name=name, group=SKIN_GROUP, contype=0, conaffinity=0, mass=0.0, density=0.0, **geom)
    g.rgba = rgba
    g.material = material
    return g


def add_skin(
    spec: mujoco.MjSpec,
    skin_rgba: np.ndarray,
    sleeve_rgba: np.ndarray,
    *,
    radius_mm: float = 0.8,
    tip_mm: float = 1.5,
    knuckle_mm: float = 2.0,
    forearm_mm: float = 70.0,
    wrist_deg: float = 25.0,
) -> tuple[list[str], list[str]]:
    """Add the skin to a hand spec in place. Returns (skin geom names, sleeve geom names).

    Materials ``skin`` and ``sleeve`` are created here (matte, low specular).
    """
    skin_mat = spec.add_material(name="skin", specular=0.15, shininess=0.1, reflectance=0.0)
    skin_mat.rgba = [1, 1, 1, 1]
    sleeve_mat = spec.add_material(name="sleeve", specular=0.05, shininess=0.05, reflectance=0.0)
    sleeve_mat.rgba = [1, 1, 1, 1]
    dr = radius_mm * 1e-3
    skin, sleeve = [], []
    for f in FINGERS:
        for k, ph in enumerate(PHALANGES):
            body = spec.body(f"{f}_{ph}")
            col = spec.geom(f"{f}_{ph}")
            a, b = np.array(col.fromto[:3]), np.array(col.fromto[3:])
            axis = (b - a) / np.linalg.norm(b - a)
            if k == 0:
                a = a - axis * knuckle_mm * 1e-3
            if k == 2:
                b = b + axis * tip_mm * 1e-3
            name = f"skin_{f}_{ph}"
            _visual(
                body,
                name,
                skin_rgba,
                "skin",
                type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                size=[col.size[0] + dr, 0, 0],
                fromto=np.concatenate([a, b]),
            )
            skin.append(name)
    palm = spec.body("palm")
    # Rounded palm slab: flattened ellipsoid + knuckle ridge + heel of the hand.
    _visual(
        palm,
        "skin_palm",
        skin_rgba,
        "skin",
        type=mujoco.mjtGeom.mjGEOM_ELLIPSOID,
        size=[0.043, 0.046, 0.0135 + dr],
        pos=[0.0, 0.001, -0.0005],
    )
    _visual(
        palm,
        "skin_knuckles",
        skin_rgba,
        "skin",
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        size=[0.0125 + dr, 0, 0],
        fromto=[-0.031, 0.038, 0.0, 0.030, 0.034, 0.0],
    )
    _visual(
        palm,
        "skin_heel",
        skin_rgba,
        "skin",
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        size=[0.0125 + dr, 0, 0],
        fromto=[-0.027, -0.034, -0.0005, 0.027, -0.034, -0.0005],
    )
    skin += ["skin_palm", "skin_knuckles", "skin_heel"]
    if forearm_mm > 0:
        L = forearm_mm * 1e-3
        # the forearm leaves the wrist bent ``wrist_deg`` towards the back of the hand
        a = np.radians(wrist_deg)
        d = np.array([0.0, -np.cos(a), np.sin(a)])
        _visual(
            palm,
            "sleeve_forearm",
            sleeve_rgba,
            "sleeve",
            type=mujoco.mjtGeom.mjGEOM_ELLIPSOID,
            size=[0.029, L / 2 + 0.01, 0.02],
            pos=np.array([0.0, -0.045, 0.002]) + d * L / 2,
            quat=[np.cos(-a / 2), np.sin(-a / 2), 0.0, 0.0],
        )
        sleeve.append("sleeve_forearm")
    return skin, sleeve
