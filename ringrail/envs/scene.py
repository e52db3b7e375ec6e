"""Assemble the MuJoCo model of a ring-and-rail scene from a RailSpec, once per process.

``assets/scene.xml`` (which includes ``assets/psm.xml``) is loaded into an
``mujoco.MjSpec``; the wire (capsule chain + tube mesh) and the ring (capsules + torus
mesh) are added to it, the PSM base is moved so that its RCM sits above the middle of
the rail, the sensors the rollouts read are added, and the spec is compiled.
:func:`load_scene` keeps the compiled scenes of the last few rails, so that building a
second environment on the same rail costs a model copy.
"""

from __future__ import annotations

import copy
import functools
from dataclasses import dataclass, field

import mujoco
import numpy as np

from ringrail.assets import asset_path
from ringrail.envs.limits import ARM_JOINTS
from ringrail.envs.psm_kinematics import RING_IN_TIP_ROT, TOOL_TIP
from ringrail.envs.reach import DEFAULT_RCM_HEIGHT, rcm_position
from ringrail.errors import SceneError
from ringrail.geometry import Rail, RailSpec
from ringrail.geometry.mesh import torus_arrays, tube_arrays
from ringrail.geometry.pieces import ring_capsules, wire_capsules
from ringrail.geometry.rotations import mat_to_quat

RING_CAPSULES = 24
# Sensors of the ring read by rollouts (and by steps): one entry per name, in this order.
RING_SENSORS = ("ring_contacts", "ring_pos", "ring_quat", "ring_axis")
# Compiled scenes kept per process (a scene of the default rail is ~1 MB).
CACHE_SIZE = 8


@dataclass
class Scene:
    """A compiled scene and where its pieces are.

    Attributes:
        model: the compiled ``mujoco.MjModel``.
        rail: the :class:`ringrail.geometry.Rail` it was built from.
        rcm: world position of the PSM's remote centre of motion, shape (3,).
        xml: the assembled MJCF text (for inspection or saving).
        kinematic_model: the same arm and ring-centre site without the rail or any
            ring geometry; cheap forward kinematics for IK.
        memo: results derived from the scene that its users share (the environment
            keeps the IK solution of the start pose found by its reachability check).
    """

    model: mujoco.MjModel
    kinematic_model: mujoco.MjModel
    rail: Rail
    rcm: np.ndarray
    xml: str
    memo: dict = field(default_factory=dict)


def ring_in_wrist_frame(core_radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Ring-centre position (3,) and quaternion (4,) in the wrist-yaw link frame."""
    t = TOOL_TIP.copy()
    pos = t[:3, 3] + t[:3, :3] @ np.array([0.0, 0.0, core_radius])
    rot = t[:3, :3] @ RING_IN_TIP_ROT
    return pos, mat_to_quat(rot)


@functools.lru_cache(maxsize=CACHE_SIZE)
def _compiled_scene(rail_spec: RailSpec, rcm_height: float) -> Scene:
    # RailSpec is a frozen (hashable, value-equal) dataclass: it is the cache key itself.
    return build_scene(rail_spec, rcm_height)


def load_scene(
    rail_spec: RailSpec, rcm_height: float = DEFAULT_RCM_HEIGHT, width: int = 640, height: int = 480
) -> Scene:
    """The scene of a rail, compiled once per process and copied for each caller.

    The compiled models are cached per (rail spec, RCM height); each call returns fresh
    copies of them (environments recolour the LED and change rendering options in their
    own model), sharing the immutable :class:`~ringrail.geometry.Rail`.

    Args:
        rail_spec: the rail.
        rcm_height: RCM height above the wire's mean height, metres.
        width, height: largest off-screen render size needed, pixels.

    Returns:
        :class:`Scene`.

    Raises:
        ringrail.errors.SceneError: MuJoCo rejects the assembled model.
    """
    scene = _compiled_scene(rail_spec, float(rcm_height))
    model = copy.deepcopy(scene.model)
    model.vis.global_.offwidth = max(int(width), 64)
    model.vis.global_.offheight = max(int(height), 64)
    return Scene(
        model=model,
        kinematic_model=copy.deepcopy(scene.kinematic_model),
        rail=scene.rail,
        rcm=scene.rcm.copy(),
        xml=scene.xml,
        memo=scene.memo,
    )


def build_scene(
    rail_spec: RailSpec, rcm_height: float = DEFAULT_RCM_HEIGHT, width: int = 640, height: int = 480
) -> Scene:
    """Build and compile the scene for one rail (uncached; see :func:`load_scene`).

    Args:
        rail_spec: the rail.
        rcm_height: RCM height above the wire's mean height, metres.
        width, height: largest off-screen render size needed, pixels.

    Returns:
        :class:`Scene`.

    Raises:
        ringrail.errors.SceneError: MuJoCo rejects the assembled model.
    """
    rail = Rail(rail_spec)
    spec = mujoco.MjSpec.from_file(asset_path("scene.xml"))
    for name in ARM_JOINTS:
        # The servos' reference (their act, integrating the reference velocity in ctrl)
        # is used in the same substep it is integrated in, as a position servo would use
        # ctrl = the reference at the end of the substep. MJCF's intvelocity shortcut has
        # no actearly attribute (general actuators do, but have no inheritrange).
        spec.actuator(name + "_servo").actearly = 1
    spec.visual.global_.offwidth = max(int(width), 64)
    spec.visual.global_.offheight = max(int(height), 64)

    rcm = rcm_position(rail, rcm_height)
    base = spec.body("psm_base")
    base.pos = rcm

    # ---- ring: rigidly held in the jaws (a child of the wrist-yaw link)
    pos, quat = ring_in_wrist_frame(rail_spec.ring_core_radius)
    ring = spec.body("psm_wrist_yaw_link").add_body(name="ring", pos=pos, quat=quat)
    ring.add_site(name="ring_center", size=[0.001, 0, 0], group=4)
    try:
        kinematic_model = spec.copy().compile()
    except Exception as exc:
        raise SceneError(
            f"MuJoCo could not compile the arm for rail {rail_spec.name!r}: {exc}"
        ) from exc
    # ---- wire: static body, capsule chain for contact, tube mesh for the eye
    wire = spec.worldbody.add_body(name="rail")
    wire_cls = spec.find_default("wire_collision")
    for k, (a, b) in enumerate(wire_capsules(rail)):
        g = wire.add_geom(name=f"wire_capsule_{k:03d}", default=wire_cls)
        g.type = mujoco.mjtGeom.mjGEOM_CAPSULE
        g.fromto = np.concatenate([a, b])
        g.size = [rail_spec.wire_radius, 0, 0]
    # Visual tube: a ring of 8 vertices every 2 mm is smooth at any sensible camera
    # distance and keeps the software (llvmpipe) rasteriser fast.
    centreline = rail.point(
        np.linspace(0.0, rail.length, max(2, int(round(rail.length / 0.002)) + 1))
    )
    _add_mesh(spec, "wire_tube", tube_arrays(centreline, rail_spec.wire_radius, n_sides=8))
    vis = spec.find_default("wire_visual")
    wire.add_geom(
        name="wire_tube_geom", default=vis, type=mujoco.mjtGeom.mjGEOM_MESH, meshname="wire_tube"
    )
    for k, end in enumerate(rail.post_points):
        post = np.array([[end[0], end[1], end[2]], [end[0], end[1], 0.0]])
        _add_mesh(spec, f"wire_post_{k}", tube_arrays(post, rail_spec.wire_radius, n_sides=12))
        wire.add_geom(
            name=f"wire_post_{k}_geom",
            default=vis,
            type=mujoco.mjtGeom.mjGEOM_MESH,
            meshname=f"wire_post_{k}",
        )

    ring_cls = spec.find_default("ring_collision")
    for k, (a, b) in enumerate(ring_capsules(rail_spec.ring_core_radius, RING_CAPSULES)):
        g = ring.add_geom(name=f"ring_capsule_{k:02d}", default=ring_cls)
        g.type = mujoco.mjtGeom.mjGEOM_CAPSULE
        g.fromto = np.concatenate([a, b])
        g.size = [rail_spec.ring_tube_radius, 0, 0]
    _add_mesh(
        spec, "ring_torus", torus_arrays(rail_spec.ring_core_radius, rail_spec.ring_tube_radius)
    )
    ring.add_geom(
        name="ring_torus_geom",
        default=spec.find_default("ring_visual"),
        type=mujoco.mjtGeom.mjGEOM_MESH,
        meshname="ring_torus",
    )
    _add_ring_sensors(spec)
    try:
        model = spec.compile()
    except Exception as exc:  # MuJoCo raises ValueError with its compiler message
        raise SceneError(
            f"MuJoCo could not compile the scene for rail {rail_spec.name!r}: {exc}"
        ) from exc
    return Scene(
        model=model, kinematic_model=kinematic_model, rail=rail, rcm=rcm, xml=spec.to_xml()
    )


def _add_ring_sensors(spec: mujoco.MjSpec) -> None:
    """The sensors of :data:`RING_SENSORS`: what a rollout needs to label each substep.

    ``ring_contacts`` counts the ring-wire contacts (MuJoCo's contact sensor, data
    "found"); the frame sensors give the ring centre and its orientation exactly as
    ``site_xpos`` / ``site_xmat`` do (the axis is the matrix's z column).
    """
    site, body = mujoco.mjtObj.mjOBJ_SITE, mujoco.mjtObj.mjOBJ_BODY
    found = 1 << int(mujoco.mjtConDataField.mjCONDATA_FOUND)
    spec.add_sensor(
        name="ring_contacts",
        type=mujoco.mjtSensor.mjSENS_CONTACT,
        objtype=body,
        objname="ring",
        reftype=body,
        refname="rail",
        intprm=[found, 0, 1],
    )
    for name, kind in (
        ("ring_pos", mujoco.mjtSensor.mjSENS_FRAMEPOS),
        ("ring_quat", mujoco.mjtSensor.mjSENS_FRAMEQUAT),
        ("ring_axis", mujoco.mjtSensor.mjSENS_FRAMEZAXIS),
    ):
        spec.add_sensor(name=name, type=kind, objtype=site, objname="ring_center")


def _add_mesh(spec: mujoco.MjSpec, name: str, mesh: tuple[np.ndarray, np.ndarray]) -> None:
    vertices, faces = mesh
    m = spec.add_mesh(name=name)
    m.uservert = np.asarray(vertices, dtype=np.float32).ravel()
    m.userface = np.asarray(faces, dtype=np.int32).ravel()
    # Drawing only: a shell inertia avoids volume checks on these thin meshes.
    m.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
