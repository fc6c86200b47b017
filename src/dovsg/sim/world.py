"""A :class:`~dovsg.sim.spec.WorldSpec` built in its own PyBullet client (``p.DIRECT``).

Every call passes ``physicsClientId``, so several worlds coexist in one process. Furniture is
fixed (mass 0) multi-link bodies; small objects are dynamic. Instance ids (the values of the
ground-truth masks) are assigned in spec order, so they are stable across reloads and changes
(new objects are appended).
"""

from __future__ import annotations

import atexit
import json
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from PIL import Image

from dovsg.sim.kinematics import quat_to_matrix
from dovsg.sim.objects import container_boxes, stave_yaws
from dovsg.sim.spec import Box, FurnitureSpec, ObjectSpec, SimError, TextureSpec, WorldSpec
from dovsg.sim.textures import render_texture

_TEXTURE_DIR: Path | None = None
_TEXTURE_FILES: dict[str, Path] = {}


def _texture_file(spec: TextureSpec) -> Path:
    """PNG of a texture, rendered once per process (worlds are rebuilt often: changes, trials)."""
    global _TEXTURE_DIR
    key = json.dumps([spec.kind, spec.seed, spec.colors, spec.size])
    if key not in _TEXTURE_FILES or not _TEXTURE_FILES[key].is_file():
        if _TEXTURE_DIR is None or not _TEXTURE_DIR.is_dir():
            _TEXTURE_DIR = Path(tempfile.mkdtemp(prefix="dovsg-sim-tex-"))
            atexit.register(shutil.rmtree, _TEXTURE_DIR, True)
        path = _TEXTURE_DIR / f"{len(_TEXTURE_FILES):05d}.png"
        Image.fromarray(render_texture(spec)).save(path, compress_level=0)  # speed, not size
        _TEXTURE_FILES[key] = path
    return _TEXTURE_FILES[key]


def _pybullet() -> Any:
    try:
        import pybullet
    except ImportError as exc:  # pragma: no cover - the sim extra is part of the dev install
        raise SimError("the simulator needs pybullet: pip install 'dovsg[sim]'") from exc
    return pybullet


@dataclass(frozen=True)
class Instance:
    """One ground-truth instance: a body, or a named link (drawer, door, handle)."""

    instance_id: int
    gt_id: str
    label: str
    key: str
    category: str  # structure | furniture | part | object
    uid: int
    link: int  # -1: the body (base and unnamed links)
    parent_gt: str | None = None  # articulation parent of a part


class SimWorld:
    """The live simulation of one world spec. Use as a context manager (closes the client)."""

    def __init__(self, spec: WorldSpec, *, gravity: float = -9.81) -> None:
        self.p = _pybullet()
        self.spec = spec
        self.client: int = self.p.connect(self.p.DIRECT)
        self.p.setGravity(0, 0, gravity, physicsClientId=self.client)
        self.instances: list[Instance] = []
        self.uid_of: dict[str, int] = {}
        self.link_of: dict[tuple[str, str], int] = {}
        self.local_aabb: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]] = {}
        self._textures: dict[str, int] = {}
        self._lut: NDArray[np.int32] | None = None  # rebuilt when bodies come or go
        try:
            self._build()
        except Exception:
            self.close()
            raise

    # ---- lifecycle -----------------------------------------------------------------------
    def __enter__(self) -> SimWorld:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self.client >= 0:
            if self.p.isConnected(physicsClientId=self.client):
                self.p.disconnect(physicsClientId=self.client)
            self.client = -1

    # ---- building ------------------------------------------------------------------------
    def _texture(self, name: str | None) -> int | None:
        if name is None:
            return None
        if name not in self._textures:
            spec = next((t for t in self.spec.textures if t.name == name), None)
            if spec is None:
                raise SimError(f"world uses texture {name!r} but does not define it")
            path = _texture_file(spec)
            self._textures[name] = self.p.loadTexture(str(path), physicsClientId=self.client)
        return self._textures[name]

    def _add_instance(
        self,
        gt_id: str,
        label: str,
        key: str,
        category: str,
        uid: int,
        link: int,
        parent: str | None = None,
    ) -> None:
        self.instances.append(
            Instance(len(self.instances) + 1, gt_id, label, key, category, uid, link, parent)
        )

    def _boxes_shapes(self, boxes: list[Box], yaws: list[float] | None = None) -> tuple[int, int]:
        p, c = self.p, self.client
        orient = [p.getQuaternionFromEuler([0, 0, y]) for y in (yaws or [0.0] * len(boxes))]
        col = p.createCollisionShapeArray(
            [p.GEOM_BOX] * len(boxes),
            halfExtents=[b.half for b in boxes],
            collisionFramePositions=[b.center for b in boxes],
            collisionFrameOrientations=orient,
            physicsClientId=c,
        )
        vis = p.createVisualShapeArray(
            [p.GEOM_BOX] * len(boxes),
            halfExtents=[b.half for b in boxes],
            visualFramePositions=[b.center for b in boxes],
            visualFrameOrientations=orient,
            rgbaColors=[b.rgba for b in boxes],
            physicsClientId=c,
        )
        return col, vis

    def _build(self) -> None:
        p, c, room = self.p, self.client, self.spec.room
        w, d, t, h = room.width, room.depth, room.wall_thickness, room.wall_height
        shell = [
            ("floor", "floor", [0, 0, -0.05], [w / 2 + t, d / 2 + t, 0.05], room.floor_texture)
        ]
        for i, (cx, cy, hx, hy) in enumerate(
            [
                (0, -d / 2 - t / 2, w / 2 + t, t / 2),
                (w / 2 + t / 2, 0, t / 2, d / 2),
                (0, d / 2 + t / 2, w / 2 + t, t / 2),
                (-w / 2 - t / 2, 0, t / 2, d / 2),
            ]
        ):
            own = f"{room.wall_texture}_{i}"  # one picture arrangement per wall: no aliasing
            tex = own if any(t.name == own for t in self.spec.textures) else room.wall_texture
            shell.append((f"wall_{i}", "wall", [cx, cy, h / 2], [hx, hy, h / 2], tex))
        for key, label, pos, half, tex in shell:
            col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=c)
            vis = p.createVisualShape(
                p.GEOM_BOX, halfExtents=half, rgbaColor=[1, 1, 1, 1], physicsClientId=c
            )
            uid = p.createMultiBody(0, col, vis, basePosition=pos, physicsClientId=c)
            self._apply_texture(uid, -1, tex, 1)
            self.uid_of[key] = uid
            gt_id = "floor" if key == "floor" else f"body:{uid}"
            self._add_instance(gt_id, label, key, "structure", uid, -1)
        for f in self.spec.furniture:
            self._build_furniture(f)
        for o in self.spec.objects:
            self._build_object(o)

    def _apply_texture(self, uid: int, link: int, name: str | None, n_shapes: int) -> None:
        tex = self._texture(name)
        if tex is None:
            return
        for i in range(n_shapes):
            self.p.changeVisualShape(
                uid, link, shapeIndex=i, textureUniqueId=tex, physicsClientId=self.client
            )

    def _build_furniture(self, f: FurnitureSpec) -> None:
        p, c = self.p, self.client
        index = {part.name: i for i, part in enumerate(f.parts)}
        cols, viss = zip(*(self._boxes_shapes(part.boxes) for part in f.parts), strict=True)
        joint_type = {
            "fixed": p.JOINT_FIXED,
            "prismatic": p.JOINT_PRISMATIC,
            "revolute": p.JOINT_REVOLUTE,
        }
        uid = p.createMultiBody(
            0,
            -1,
            -1,
            basePosition=[f.position[0], f.position[1], 0.0],
            baseOrientation=p.getQuaternionFromEuler([0, 0, f.yaw]),
            linkMasses=[0.0] * len(f.parts),
            linkCollisionShapeIndices=list(cols),
            linkVisualShapeIndices=list(viss),
            linkPositions=[part.origin for part in f.parts],
            linkOrientations=[
                p.getQuaternionFromEuler([0, 0, part.origin_yaw]) for part in f.parts
            ],
            linkInertialFramePositions=[[0, 0, 0]] * len(f.parts),
            linkInertialFrameOrientations=[[0, 0, 0, 1]] * len(f.parts),
            linkParentIndices=[
                0 if part.parent is None else index[part.parent] + 1 for part in f.parts
            ],
            linkJointTypes=[joint_type[part.joint] for part in f.parts],
            linkJointAxis=[part.axis for part in f.parts],
            physicsClientId=c,
        )
        self.uid_of[f.key] = uid
        body_gt = f"body:{uid}"
        self._add_instance(body_gt, f.label, f.key, "furniture", uid, -1)
        for i, part in enumerate(f.parts):
            self.link_of[(f.key, part.name)] = i
            self._apply_texture(uid, i, part.texture, len(part.boxes))
            if part.joint != "fixed" or part.parent is not None:
                p.resetJointState(uid, i, f.joints.get(part.name, 0.0), physicsClientId=c)
            if part.label is not None:
                parent = (
                    body_gt
                    if part.parent is None or f.part(part.parent).label is None
                    else f"{body_gt}/link:{part.parent}"
                )
                self._add_instance(
                    f"{body_gt}/link:{part.name}",
                    part.label,
                    f"{f.key}/{part.name}",
                    "part",
                    uid,
                    i,
                    parent,
                )

    def _object_shapes(self, o: ObjectSpec) -> tuple[int, int]:
        p, c = self.p, self.client
        if o.shape in ("open_box", "bowl"):
            boxes = container_boxes(o)
            return self._boxes_shapes(boxes, stave_yaws(o))
        if o.shape == "box":
            kw: dict[str, Any] = {"halfExtents": o.size}
            geom = p.GEOM_BOX
        elif o.shape == "sphere":
            kw, geom = {"radius": o.size[0]}, p.GEOM_SPHERE
        elif o.shape == "cylinder":
            kw, geom = {"radius": o.size[0], "height": o.size[1]}, p.GEOM_CYLINDER
        elif o.shape == "capsule":
            kw, geom = {"radius": o.size[0], "height": o.size[1]}, p.GEOM_CAPSULE
        else:
            raise SimError(f"object {o.key}: unknown shape {o.shape!r}")
        lying = (
            p.getQuaternionFromEuler([0, np.pi / 2, 0]) if o.shape == "capsule" else [0, 0, 0, 1]
        )
        vkw = {("length" if k == "height" else k): v for k, v in kw.items()}
        col = p.createCollisionShape(geom, collisionFrameOrientation=lying, physicsClientId=c, **kw)
        vis = p.createVisualShape(
            geom, visualFrameOrientation=lying, rgbaColor=o.rgba, physicsClientId=c, **vkw
        )
        return col, vis

    def _build_object(self, o: ObjectSpec) -> None:
        p, c = self.p, self.client
        if o.shape == "mesh":
            import pybullet_data

            if o.mesh is None:
                raise SimError(f"object {o.key}: mesh shape without a mesh path")
            path = Path(pybullet_data.getDataPath()) / o.mesh
            uid = p.loadURDF(
                str(path), [0, 0, 0], [0, 0, 0, 1], globalScaling=o.mesh_scale, physicsClientId=c
            )
            p.changeVisualShape(uid, -1, rgbaColor=o.rgba, physicsClientId=c)
            p.changeDynamics(uid, -1, mass=o.mass, physicsClientId=c)
        else:
            col, vis = self._object_shapes(o)
            uid = p.createMultiBody(o.mass, col, vis, [0, 0, 0], [0, 0, 0, 1], physicsClientId=c)
        n_shapes = len(container_boxes(o)) if o.shape in ("open_box", "bowl") else 1
        self._apply_texture(uid, -1, o.texture, n_shapes)
        lo, hi = p.getAABB(uid, -1, physicsClientId=c)
        self.local_aabb[o.key] = (np.asarray(lo), np.asarray(hi))
        pos = list(o.position)
        if o.drop_z is not None:  # generation: rest the lowest point just above the support
            rot = quat_to_matrix(o.orientation)
            corners = np.array(
                [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
            )
            pos[2] = o.drop_z + 0.002 - float((corners @ rot.T)[:, 2].min())
        o.position = [float(v) for v in pos]
        p.resetBasePositionAndOrientation(uid, pos, o.orientation, physicsClientId=c)
        p.changeDynamics(
            uid,
            -1,
            lateralFriction=0.9,
            rollingFriction=0.003,
            spinningFriction=0.003,
            physicsClientId=c,
        )
        self.uid_of[o.key] = uid
        self._add_instance(f"body:{uid}", o.label, o.key, "object", uid, -1)

    # ---- physics and state -----------------------------------------------------------------
    def settle(self, steps: int, only: set[str] | None = None) -> None:
        """Step the physics; with ``only``, every other object is frozen (mass 0) meanwhile."""
        p, c = self.p, self.client
        frozen = [o for o in self.spec.objects if only is not None and o.key not in only]
        for o in frozen:
            p.changeDynamics(self.uid_of[o.key], -1, mass=0.0, physicsClientId=c)
        for _ in range(steps):
            p.stepSimulation(physicsClientId=c)
        for o in frozen:
            uid = self.uid_of[o.key]
            p.changeDynamics(uid, -1, mass=o.mass, physicsClientId=c)
            # restoring the mass must not leave the body with velocity from the freeze
            p.resetBaseVelocity(uid, [0, 0, 0], [0, 0, 0], physicsClientId=c)
        self.sync_spec()

    def sync_spec(self) -> None:
        """Copy the simulated object poses into the spec (what world.json stores)."""
        for o in self.spec.objects:
            pos, orn = self.p.getBasePositionAndOrientation(
                self.uid_of[o.key], physicsClientId=self.client
            )
            o.position = [float(v) for v in pos]
            o.orientation = [float(v) for v in orn]
            o.drop_z = None

    def object_pose(self, key: str) -> NDArray[np.float64]:
        pos, orn = self.p.getBasePositionAndOrientation(
            self.uid_of[key], physicsClientId=self.client
        )
        m = np.eye(4)
        m[:3, :3] = quat_to_matrix(orn)
        m[:3, 3] = pos
        return m

    def set_object_pose(self, key: str, position: list[float], orientation: list[float]) -> None:
        o = self.spec.object_by_key(key)
        o.position, o.orientation = [float(v) for v in position], [float(v) for v in orientation]
        self.p.resetBasePositionAndOrientation(
            self.uid_of[key], o.position, o.orientation, physicsClientId=self.client
        )
        self.p.resetBaseVelocity(
            self.uid_of[key], [0, 0, 0], [0, 0, 0], physicsClientId=self.client
        )

    def set_joint(self, furniture_key: str, part: str, value: float) -> None:
        f = self.spec.furniture_by_key(furniture_key)
        f.joints[part] = float(value)
        self.p.resetJointState(
            self.uid_of[furniture_key],
            self.link_of[(furniture_key, part)],
            float(value),
            physicsClientId=self.client,
        )

    def add_object(self, o: ObjectSpec) -> Instance:
        """Append a new object (an Appearance change); it gets the next instance id."""
        self.spec.objects.append(o)
        self._build_object(o)
        self._lut = None
        return self.instances[-1]

    def remove_last_object(self) -> None:
        """Undo :meth:`add_object` (a placement that did not work out)."""
        o = self.spec.objects.pop()
        inst = self.instances.pop()
        self.p.removeBody(inst.uid, physicsClientId=self.client)
        del self.uid_of[o.key]
        self.local_aabb.pop(o.key, None)
        self._lut = None

    def aabb(self, inst: Instance) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """World AABB of an instance (a body: its base and unnamed links)."""
        p, c = self.p, self.client
        if inst.link >= 0 or inst.category in ("object", "structure"):
            lo, hi = p.getAABB(inst.uid, inst.link, physicsClientId=c)
            return np.asarray(lo), np.asarray(hi)
        f = self.spec.furniture_by_key(inst.key)
        links = [i for i, part in enumerate(f.parts) if part.label is None]
        boxes = [p.getAABB(inst.uid, i, physicsClientId=c) for i in links]
        return np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)

    def narrow_width(self, inst: Instance) -> float:
        """The object's narrow horizontal side: what the gripper must span. From the spec
        for primitives (a rotated box's world AABB overstates it), else the world AABB."""
        spec = self.spec.object_by_key(inst.key)
        if spec.shape == "box":
            return float(2 * min(spec.size[0], spec.size[1]))
        if spec.shape in ("cylinder", "capsule", "sphere"):
            return float(2 * spec.size[0])
        lo, hi = self.aabb(inst)
        return float(np.min(hi[:2] - lo[:2]))

    def instance_lut(self) -> NDArray[np.int32]:
        """(bodies, links + 1) table: segmentation (uid, link) -> instance id (0: none)."""
        if self._lut is not None:
            return self._lut
        p, c = self.p, self.client
        n_links = max(p.getNumJoints(i.uid, physicsClientId=c) for i in self.instances) + 1
        lut = np.zeros((max(i.uid for i in self.instances) + 1, n_links + 1), dtype=np.int32)
        for inst in self.instances:
            if inst.link < 0:
                lut[inst.uid, :] = inst.instance_id  # base and every unnamed link
        for inst in self.instances:
            if inst.link >= 0:
                lut[inst.uid, inst.link + 1] = inst.instance_id
        self._lut = lut
        return lut

    def instance_records(self) -> dict[int, dict[str, Any]]:
        """The gt/instances.json records: instance id -> id, label, key, category."""
        out = {}
        for i in self.instances:
            rec: dict[str, Any] = {
                "id": i.gt_id,
                "label": i.label,
                "key": i.key,
                "category": i.category,
            }
            if i.parent_gt:
                rec["parent"] = i.parent_gt
            out[i.instance_id] = rec
        return out

    def instance_by_key(self, key: str) -> Instance:
        for i in self.instances:
            if i.key == key:
                return i
        raise SimError(f"no instance {key!r}")


def build_world(spec: WorldSpec, settle_steps: int = 0) -> SimWorld:
    world = SimWorld(spec)
    if settle_steps:
        world.settle(settle_steps)
    return world
