"""Generate the G1 29-DoF MJCF (``assets/g1/g1_29dof.xml`` + ``assets/g1/scene.xml``) from the
official Unitree URDF and the robot facts in ``sdamp.robot.g1``.

What it writes (see docs/model.md):
- a floating base (free joint ``floating_base_joint`` on ``pelvis``) and one body per URDF link
  that has an inertial (fixed links such as ``head_link`` are bodies without joints); the URDF's
  masses, inertia tensors (as exact principal moments + frame), joint origins (rpy -> quaternion),
  axes and limits, unrounded;
- per-joint armature, damping, friction loss and one ``motor`` per joint (ctrlrange +-effort)
  from g1.py, in ``g1.JOINT_NAMES`` order;
- collision primitives (capsules, spheres, a box) fitted to the STL meshes, with contype /
  conaffinity bits that restrict self-collision to leg-leg and arm-torso/thigh;
- IMU site and sensors, foot sole sites with touch sensors, and the keyframe ``stand`` whose
  pelvis height puts the lowest foot collision point on z = 0 (computed with MuJoCo FK).

Usage::

    python tools/make_g1_mjcf.py                   # (re)write the committed files
    python tools/make_g1_mjcf.py --check           # exit 1 with a diff summary if they are stale
    python tools/make_g1_mjcf.py --meshes DIR      # also write *_visual.xml with the STL meshes

Exit status 2 with a message naming the file for a missing or malformed URDF or mesh.
"""

from __future__ import annotations

import argparse
import dataclasses
import difflib
import math
import os
import re
import sys
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

from sdamp.robot import g1

DEFAULT_URDF = ROOT.parent / "shared" / "robots" / "g1_29dof" / "g1_29dof_rev_1_0.urdf"
ASSET_DIR = ROOT / "assets" / "g1"
ROBOT_FILE = "g1_29dof.xml"
SCENE_FILE = "scene.xml"
ROBOT_VISUAL_FILE = "g1_29dof_visual.xml"
SCENE_VISUAL_FILE = "scene_visual.xml"
TIMESTEP_S = 0.005
INTEGRATOR = "Euler"  # MuJoCo 2.2 knows Euler, RK4, implicit; see docs/model.md


class GeneratorError(Exception):
    """A bad input file or value; main() prints it and exits with status 2."""


@dataclass
class Inertial:
    """Link inertial: mass (kg), COM position in the link frame (m), inertia about the COM in the
    link frame (kg m^2) as (ixx, iyy, izz, ixy, ixz, iyz)."""

    mass: float
    pos: tuple[float, float, float]
    rpy: tuple[float, float, float]
    inertia: tuple[float, float, float, float, float, float]


@dataclass
class Link:
    name: str
    inertial: Inertial | None
    visual_meshes: list[str] = field(default_factory=list)


@dataclass
class Joint:
    """URDF joint: origin of the child frame in the parent frame (m, rad rpy), axis in the child
    frame, limits (rad)."""

    name: str
    type: str
    parent: str
    child: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    axis: tuple[float, float, float]
    lower: float | None
    upper: float | None


@dataclass
class Urdf:
    path: Path
    links: dict[str, Link]
    joints: list[Joint]

    def child_joints(self, link: str) -> list[Joint]:
        return [j for j in self.joints if j.parent == link]

    def root(self) -> str:
        children = {j.child for j in self.joints}
        roots = [n for n in self.links if n not in children]
        if len(roots) != 1:
            raise GeneratorError(f"{self.path}: expected one root link, found {roots}")
        return roots[0]


def _floats(text: str | None, n: int, what: str, path: Path) -> tuple[float, ...]:
    if text is None:
        return (0.0,) * n
    try:
        values = tuple(float(v) for v in text.split())
    except ValueError:
        raise GeneratorError(f"{path}: {what} = {text!r} is not {n} numbers") from None
    if len(values) != n or not all(math.isfinite(v) for v in values):
        raise GeneratorError(f"{path}: {what} = {text!r} is not {n} finite numbers")
    return values


def parse_urdf(path: Path) -> Urdf:
    """Read the links (inertials, visual meshes) and joints of a URDF file."""
    path = Path(path)
    if not path.is_file():
        raise GeneratorError(f"URDF not found: {path} (set --urdf or SDAMP_G1_URDF)")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as e:
        raise GeneratorError(f"{path}: not valid XML: {e}") from None
    links: dict[str, Link] = {}
    for el in root.findall("link"):
        name = el.get("name")
        inertial = None
        ie = el.find("inertial")
        if ie is not None:
            origin = ie.find("origin")
            mass_el, inertia_el = ie.find("mass"), ie.find("inertia")
            if mass_el is None or inertia_el is None:
                raise GeneratorError(f"{path}: link {name}: inertial without mass or inertia")
            mass = _floats(mass_el.get("value"), 1, f"link {name} mass", path)[0]
            inertia = tuple(
                _floats(inertia_el.get(k), 1, f"link {name} inertia {k}", path)[0]
                for k in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")
            )
            inertial = Inertial(
                mass=mass,
                pos=_floats(origin.get("xyz") if origin is not None else None, 3, f"link {name} inertial xyz", path),
                rpy=_floats(origin.get("rpy") if origin is not None else None, 3, f"link {name} inertial rpy", path),
                inertia=inertia,
            )
        meshes = [m.get("filename") for m in el.findall("visual/geometry/mesh")]
        links[name] = Link(name, inertial, meshes)
    joints: list[Joint] = []
    for el in root.findall("joint"):
        name = el.get("name")
        origin = el.find("origin")
        axis = el.find("axis")
        limit = el.find("limit")
        lower = upper = None
        if limit is not None and el.get("type") in ("revolute", "prismatic"):
            lower = _floats(limit.get("lower"), 1, f"joint {name} lower", path)[0]
            upper = _floats(limit.get("upper"), 1, f"joint {name} upper", path)[0]
        parent, child = el.find("parent"), el.find("child")
        if parent is None or child is None or parent.get("link") not in links or child.get("link") not in links:
            raise GeneratorError(f"{path}: joint {name}: parent/child missing or not a link")
        joints.append(Joint(
            name=name, type=el.get("type"),
            parent=parent.get("link"), child=child.get("link"),
            xyz=_floats(origin.get("xyz") if origin is not None else None, 3, f"joint {name} xyz", path),
            rpy=_floats(origin.get("rpy") if origin is not None else None, 3, f"joint {name} rpy", path),
            axis=_floats(axis.get("xyz") if axis is not None else "1 0 0", 3, f"joint {name} axis", path),
            lower=lower, upper=upper,
        ))
    return Urdf(path, links, joints)


def rpy_to_quat_wxyz(rpy: tuple[float, float, float]) -> np.ndarray:
    """URDF fixed-axis roll-pitch-yaw (R = Rz(y) Ry(p) Rx(r)) -> unit quaternion (w, x, y, z)."""
    r, p, y = (0.5 * a for a in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ])


def quat_to_mat(q: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) -> 3x3 rotation matrix."""
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def mat_to_quat_wxyz(rot: np.ndarray) -> np.ndarray:
    """3x3 rotation matrix -> unit quaternion (w, x, y, z) with w >= 0 (Shepperd's method)."""
    t = np.trace(rot)
    k = int(np.argmax([t, rot[0, 0], rot[1, 1], rot[2, 2]]))
    if k == 0:
        s = 2.0 * math.sqrt(1.0 + t)
        q = [0.25 * s, (rot[2, 1] - rot[1, 2]) / s, (rot[0, 2] - rot[2, 0]) / s, (rot[1, 0] - rot[0, 1]) / s]
    elif k == 1:
        s = 2.0 * math.sqrt(1.0 + rot[0, 0] - rot[1, 1] - rot[2, 2])
        q = [(rot[2, 1] - rot[1, 2]) / s, 0.25 * s, (rot[0, 1] + rot[1, 0]) / s, (rot[0, 2] + rot[2, 0]) / s]
    elif k == 2:
        s = 2.0 * math.sqrt(1.0 + rot[1, 1] - rot[0, 0] - rot[2, 2])
        q = [(rot[0, 2] - rot[2, 0]) / s, (rot[0, 1] + rot[1, 0]) / s, 0.25 * s, (rot[1, 2] + rot[2, 1]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + rot[2, 2] - rot[0, 0] - rot[1, 1])
        q = [(rot[1, 0] - rot[0, 1]) / s, (rot[0, 2] + rot[2, 0]) / s, (rot[1, 2] + rot[2, 1]) / s, 0.25 * s]
    q = np.array(q)
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def principal_inertia(inert: Inertial) -> tuple[np.ndarray, np.ndarray | None]:
    """URDF inertia tensor about the COM -> (principal moments (kg m^2), frame quaternion (w, x, y,
    z) in the link frame, or None when the tensor is already diagonal in the link frame).

    R diag(moments) R^T reproduces the URDF tensor to double rounding (numpy's symmetric
    eigensolver); MuJoCo's own fullinertia decomposition is only good to ~1e-10 kg m^2.
    """
    ixx, iyy, izz, ixy, ixz, iyz = inert.inertia
    frame = quat_to_mat(rpy_to_quat_wxyz(inert.rpy))
    if ixy == 0.0 and ixz == 0.0 and iyz == 0.0:
        return np.array([ixx, iyy, izz]), (rpy_to_quat_wxyz(inert.rpy) if any(inert.rpy) else None)
    tensor = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    moments, vectors = np.linalg.eigh(tensor)
    if np.linalg.det(vectors) < 0:
        vectors[:, 0] = -vectors[:, 0]
    if np.any(moments <= 0):
        raise GeneratorError(f"link inertia {inert.inertia} is not positive definite")
    return moments, mat_to_quat_wxyz(frame @ vectors)


def fmt(values) -> str:
    """Space-separated shortest round-trip representation of floats (exact in the file)."""
    if np.isscalar(values):
        values = [values]
    out = []
    for v in values:
        v = float(v)
        if v == 0.0:
            v = 0.0  # no "-0.0"
        out.append(repr(v))
    return " ".join(out)


def fmt_fit(values) -> str:
    """Fitted primitive sizes (design choices, not URDF facts): rounded to 0.1 mm."""
    return fmt([round(float(v), 4) for v in np.atleast_1d(values)])


def read_stl(path: Path) -> np.ndarray:
    """Vertices of a binary or ASCII STL file. Shape: (3 * triangles, 3), metres."""
    path = Path(path)
    if not path.is_file():
        raise GeneratorError(f"mesh not found: {path}")
    data = path.read_bytes()
    if len(data) >= 84:
        n = int.from_bytes(data[80:84], "little")
        if 84 + 50 * n == len(data):
            tri = np.frombuffer(data, dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]),
                                count=n, offset=84)
            return tri["v"].reshape(-1, 3).astype(np.float64)
    text = data.decode("ascii", errors="replace")
    verts = [tuple(float(t) for t in line.split()[1:4]) for line in text.splitlines()
             if line.strip().startswith("vertex")]
    if not verts:
        raise GeneratorError(f"{path}: neither binary nor ASCII STL")
    return np.array(verts)


@dataclass(frozen=True)
class Clip:
    """Keep only vertices inside this link-frame box (None = unbounded), metres."""

    lo: tuple[float | None, float | None, float | None] = (None, None, None)
    hi: tuple[float | None, float | None, float | None] = (None, None, None)

    def apply(self, v: np.ndarray) -> np.ndarray:
        keep = np.ones(len(v), dtype=bool)
        for k in range(3):
            if self.lo[k] is not None:
                keep &= v[:, k] >= self.lo[k]
            if self.hi[k] is not None:
                keep &= v[:, k] <= self.hi[k]
        return v[keep]


TO_CHILD_JOINT = "to_child_joint"  # GeomFit.axis: along the bone, towards the link's child joint


@dataclass(frozen=True)
class GeomFit:
    """How to fit one collision primitive to a link's mesh.

    kind: 'capsule' along ``axis`` (a link-frame direction, or TO_CHILD_JOINT; its radius is the mean half-extent
    of the mesh across the axis, scaled by ``radius_scale``, its ends reach the mesh's extent along
    the axis), 'sphere' (bbox centre, mean half-extent), or 'box' (axis-aligned bbox).
    mesh: link whose STL is fitted (defaults to the geom's own link); it is expressed in the
    geom's link frame through the fixed-joint chain. group: collision group, see CONTACT_BITS.
    """

    name: str
    kind: str
    group: str
    axis: tuple[float, float, float] | str = (0.0, 0.0, 1.0)
    mesh: str | None = None
    clip: Clip = Clip()
    radius_scale: float = 1.0
    shrink: float = 0.0  # subtracted from box half-sizes / capsule ends (m)


# Collision groups as (contype, conaffinity). Floor: contype 1, conaffinity 1. Two geoms collide
# when (contype_a & conaffinity_b) or (contype_b & conaffinity_a). Robot contypes never include
# bit 0, so robot geoms only collide with each other where a conaffinity names the other's bit.
_LEFT_LEG, _RIGHT_LEG, _TRUNK, _ARM = 2, 4, 8, 16
CONTACT_BITS: dict[str, tuple[int, int]] = {
    "left_leg": (_LEFT_LEG, 1 | _RIGHT_LEG),
    "right_leg": (_RIGHT_LEG, 1 | _LEFT_LEG),
    "left_thigh": (_LEFT_LEG, 1 | _RIGHT_LEG | _ARM),
    "right_thigh": (_RIGHT_LEG, 1 | _LEFT_LEG | _ARM),
    "trunk": (_TRUNK, 1 | _ARM),
    "arm": (_ARM, 1),
    "floor_only": (0, 1),
}

FOOT_SOLE_RADIUS = 0.015  # heel and toe capsules, m


def _side_fits(side: str) -> dict[str, list[GeomFit]]:
    s = side
    leg, thigh = f"{s}_leg", f"{s}_thigh"
    return {
        f"{s}_hip_roll_link": [GeomFit(f"{s}_hip_collision", "capsule", thigh, axis=(0, 0, 1))],
        f"{s}_hip_yaw_link": [GeomFit(f"{s}_thigh_collision", "capsule", thigh, axis=TO_CHILD_JOINT)],
        # 0.8: the knee housing widens the shin mesh's bounding box; the calf below is slimmer.
        f"{s}_knee_link": [GeomFit(f"{s}_shin_collision", "capsule", leg, axis=(0, 0, 1), radius_scale=0.8)],
        f"{s}_shoulder_roll_link": [GeomFit(f"{s}_shoulder_collision", "capsule", "floor_only", axis=(0, 0, 1))],
        f"{s}_shoulder_yaw_link": [GeomFit(f"{s}_upper_arm_collision", "capsule", "arm", axis=(0, 0, 1))],
        f"{s}_elbow_link": [GeomFit(f"{s}_forearm_collision", "capsule", "arm", axis=(1, 0, -0.1),
                                    clip=Clip(lo=(0.0, None, None)))],
        f"{s}_wrist_pitch_link": [GeomFit(f"{s}_wrist_collision", "capsule", "arm", axis=(1, 0, 0))],
        f"{s}_rubber_hand": [GeomFit(f"{s}_hand_collision", "capsule", "arm", axis=(1, 0, 0))],
    }


def collision_fits() -> dict[str, list[GeomFit]]:
    """Link name -> the collision primitives fitted on it (feet are placed separately)."""
    fits: dict[str, list[GeomFit]] = {
        "pelvis": [GeomFit("pelvis_collision", "capsule", "trunk", axis=(0, 1, 0), mesh="pelvis_contour_link")],
        "torso_link": [GeomFit("torso_collision", "box", "trunk",
                               clip=Clip(lo=(None, -0.09, 0.05), hi=(None, 0.09, None)), shrink=0.005)],
        "head_link": [GeomFit("head_collision", "capsule", "trunk", axis=(0, 0, 1))],
    }
    fits.update(_side_fits("left"))
    fits.update(_side_fits("right"))
    return fits


@dataclass
class Primitive:
    """A fitted primitive in its body's frame. kind 'capsule': p0, p1 (m), radius; 'sphere':
    center, radius; 'box': center, half sizes."""

    name: str
    kind: str
    group: str
    p0: np.ndarray
    p1: np.ndarray | None
    size: np.ndarray


def fit_primitive(fit: GeomFit, verts: np.ndarray) -> Primitive:
    """Fit ``fit`` to mesh vertices in the body frame. Shape verts: (n, 3)."""
    v = fit.clip.apply(verts)
    if len(v) < 4:
        raise GeneratorError(f"geom {fit.name}: fewer than 4 mesh vertices after clipping")
    if fit.kind == "box":
        lo, hi = v.min(0), v.max(0)
        return Primitive(fit.name, "box", fit.group, 0.5 * (lo + hi), None, 0.5 * (hi - lo) - fit.shrink)
    if fit.kind == "sphere":
        lo, hi = v.min(0), v.max(0)
        return Primitive(fit.name, "sphere", fit.group, 0.5 * (lo + hi), None,
                         np.array([fit.radius_scale * np.mean(0.5 * (hi - lo))]))
    if fit.kind != "capsule":
        raise GeneratorError(f"geom {fit.name}: unknown kind {fit.kind!r}")
    d = np.asarray(fit.axis, dtype=float)
    d /= np.linalg.norm(d)
    e1 = np.cross(d, [1.0, 0.0, 0.0] if abs(d[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(d, e1)
    t, a, b = v @ d, v @ e1, v @ e2
    ca, cb = 0.5 * (a.min() + a.max()), 0.5 * (b.min() + b.max())
    radius = fit.radius_scale * 0.5 * (0.5 * (a.max() - a.min()) + 0.5 * (b.max() - b.min()))
    t0, t1 = t.min() + radius + fit.shrink, t.max() - radius - fit.shrink
    base = ca * e1 + cb * e2
    if t1 <= t0:
        return Primitive(fit.name, "sphere", fit.group, base + 0.5 * (t.min() + t.max()) * d, None, np.array([radius]))
    return Primitive(fit.name, "capsule", fit.group, base + t0 * d, base + t1 * d, np.array([radius]))


def foot_primitives(side: str, verts: np.ndarray) -> tuple[list[Primitive], np.ndarray, np.ndarray]:
    """Heel and toe capsules across the sole of the foot mesh, plus the sole site box (centre,
    half sizes), all in the ankle roll link frame (m)."""
    lo, hi = verts.min(0), verts.max(0)
    r = FOOT_SOLE_RADIUS
    z = lo[2] + r
    prims = []
    for name, x in (("heel", lo[0] + r), ("toe", hi[0] - r)):
        prims.append(Primitive(f"{side}_foot_{name}_collision", "capsule", f"{side}_leg",
                               np.array([x, lo[1] + r, z]), np.array([x, hi[1] - r, z]), np.array([r])))
    site_center = np.array([0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), lo[2]])
    site_half = np.array([0.5 * (hi[0] - lo[0]) + 0.005, 0.5 * (hi[1] - lo[1]) + 0.005, 0.02])
    return prims, site_center, site_half


@dataclass
class MeshSource:
    """Where the STL files are: the folder the URDF's 'meshes/...' file names resolve against."""

    base: Path

    def path_of(self, urdf: Urdf, link: str) -> Path:
        names = urdf.links[link].visual_meshes
        if not names:
            raise GeneratorError(f"{urdf.path}: link {link} has no visual mesh to fit")
        return self.base / names[0]


class Builder:
    """Builds the robot MJCF tree from the URDF; ``visual_meshes`` adds STL visual geoms."""

    def __init__(self, urdf: Urdf, mesh_source: MeshSource, visual_mesh_dir: Path | None):
        self.urdf = urdf
        self.mesh_source = mesh_source
        self.visual_mesh_dir = visual_mesh_dir
        self.fits = collision_fits()
        self.joints_by_child = {j.child: j for j in urdf.joints}
        self.hinge_order: list[str] = []
        self.mesh_names: list[tuple[str, str]] = []
        self._verts_cache: dict[str, np.ndarray] = {}

    def verts(self, link: str) -> np.ndarray:
        if link not in self._verts_cache:
            self._verts_cache[link] = read_stl(self.mesh_source.path_of(self.urdf, link))
        return self._verts_cache[link]

    def fixed_transform(self, link: str, ancestor: str) -> tuple[np.ndarray, np.ndarray]:
        """Pose (R, p) of ``link`` in ``ancestor`` through fixed joints only."""
        rot, pos = np.eye(3), np.zeros(3)
        cur = link
        while cur != ancestor:
            j = self.joints_by_child[cur]
            if j.type != "fixed":
                raise GeneratorError(f"{self.urdf.path}: {link} is not fixed to {ancestor}")
            rj = quat_to_mat(rpy_to_quat_wxyz(j.rpy))
            rot, pos = rj @ rot, rj @ pos + np.asarray(j.xyz)
            cur = j.parent
        return rot, pos

    def subtree_hinges(self, link: str) -> list[str]:
        out = []
        for j in self.urdf.child_joints(link):
            if j.type in ("revolute", "continuous"):
                out.append(j.name)
            out.extend(self.subtree_hinges(j.child))
        return out

    def order_key(self, joint: Joint) -> int:
        names = ([joint.name] if joint.type != "fixed" else []) + self.subtree_hinges(joint.child)
        idx = [g1.JOINT_NAMES.index(n) for n in names if n in g1.JOINT_NAMES]
        return min(idx) if idx else -1

    def build_robot(self) -> ET.Element:
        root = ET.Element("mujoco", model=g1.ROBOT_NAME)
        ET.SubElement(root, "compiler", angle="radian", inertiafromgeom="false",
                      **({"meshdir": str(self.visual_mesh_dir)} if self.visual_mesh_dir else {}))
        ET.SubElement(root, "option", timestep=fmt(TIMESTEP_S), integrator=INTEGRATOR)
        self.add_defaults(root)
        if self.visual_mesh_dir:
            self.asset = ET.SubElement(root, "asset")
        world = ET.SubElement(root, "worldbody")
        base = self.urdf.root()
        if base != g1.BASE_BODY:
            raise GeneratorError(f"{self.urdf.path}: root link is {base!r}, expected {g1.BASE_BODY!r}")
        pelvis = ET.SubElement(world, "body", name=base, pos=fmt([0, 0, 0]))  # generate() sets the stand height
        ET.SubElement(pelvis, "freejoint", name="floating_base_joint")
        self.add_link(pelvis, base)
        if self.hinge_order != list(g1.JOINT_NAMES):
            raise GeneratorError(f"{self.urdf.path}: hinge order {self.hinge_order} differs from g1.JOINT_NAMES")
        self.add_actuators(root)
        self.add_sensors(root)
        return root

    def add_defaults(self, root: ET.Element) -> None:
        d = ET.SubElement(root, "default")
        ET.SubElement(d, "joint", limited="true")
        ET.SubElement(d, "site", group="3", rgba="1 0.2 0.2 0.3")
        col = ET.SubElement(d, "default", {"class": "collision"})
        ET.SubElement(col, "geom", group="2", rgba="0.6 0.6 0.7 1", condim="3")
        vis = ET.SubElement(d, "default", {"class": "visual"})
        ET.SubElement(vis, "geom", type="mesh", group="1", contype="0", conaffinity="0",
                      rgba="0.7 0.7 0.7 1")

    def add_link(self, body: ET.Element, link_name: str) -> None:
        link = self.urdf.links[link_name]
        inert = link.inertial
        if inert is None:
            raise GeneratorError(f"{self.urdf.path}: link {link_name} has no inertial")
        diag, quat = principal_inertia(inert)
        attrs = {"pos": fmt(inert.pos), "mass": fmt(inert.mass), "diaginertia": fmt(diag)}
        if quat is not None:
            attrs["quat"] = fmt(quat)
        ET.SubElement(body, "inertial", attrs)
        self.add_geoms(body, link_name)
        children = sorted(self.urdf.child_joints(link_name), key=self.order_key)
        for j in children:
            child = self.urdf.links[j.child]
            if j.type == "fixed" and child.inertial is None:
                if self.urdf.child_joints(j.child):
                    raise GeneratorError(f"{self.urdf.path}: massless link {j.child} has children")
                site = {"name": j.child, "pos": fmt(j.xyz)}
                if any(j.rpy):
                    site["quat"] = fmt(rpy_to_quat_wxyz(j.rpy))
                ET.SubElement(body, "site", site)
        for j in children:
            child = self.urdf.links[j.child]
            if j.type == "fixed" and child.inertial is None:
                continue
            attrs = {"name": j.child, "pos": fmt(j.xyz)}
            if any(j.rpy):
                attrs["quat"] = fmt(rpy_to_quat_wxyz(j.rpy))
            cb = ET.SubElement(body, "body", attrs)
            if j.type in ("revolute", "continuous"):
                self.add_hinge(cb, j)
            elif j.type != "fixed":
                raise GeneratorError(f"{self.urdf.path}: joint {j.name}: unsupported type {j.type!r}")
            self.add_link(cb, j.child)
        if link_name in g1.FEET_BODIES:
            self.add_foot(body, link_name)

    def add_hinge(self, body: ET.Element, j: Joint) -> None:
        if j.name not in g1.JOINT_NAMES:
            raise GeneratorError(f"{self.urdf.path}: joint {j.name!r} is not in g1.JOINT_NAMES")
        if j.lower is None or j.upper is None:
            raise GeneratorError(f"{self.urdf.path}: joint {j.name} has no limits")
        i = g1.JOINT_NAMES.index(j.name)
        self.hinge_order.append(j.name)
        ET.SubElement(body, "joint", name=j.name, type="hinge", axis=fmt(j.axis), range=fmt([j.lower, j.upper]),
                      armature=fmt(g1.ARMATURE[i]), damping=fmt(g1.JOINT_DAMPING[i]),
                      frictionloss=fmt(g1.JOINT_FRICTIONLOSS[i]))

    def add_geoms(self, body: ET.Element, link_name: str) -> None:
        for fit in self.fits.get(link_name, []):
            src = fit.mesh or link_name
            rot, pos = self.fixed_transform(src, link_name) if src != link_name else (np.eye(3), np.zeros(3))
            verts = self.verts(src) @ rot.T + pos
            if fit.axis == TO_CHILD_JOINT:
                moving = [j for j in self.urdf.child_joints(link_name) if j.type != "fixed"]
                if len(moving) != 1:
                    raise GeneratorError(f"geom {fit.name}: {link_name} needs exactly one child joint")
                fit = dataclasses.replace(fit, axis=moving[0].xyz)
            self.write_primitive(body, fit_primitive(fit, verts))
        if self.visual_mesh_dir:
            self.add_visual(body, link_name)

    def add_visual(self, body: ET.Element, link_name: str) -> None:
        for k, fname in enumerate(self.urdf.links[link_name].visual_meshes):
            mesh_name = f"{link_name}_mesh{k}" if k else f"{link_name}_mesh"
            file = Path(fname).name
            if not (self.visual_mesh_dir / file).is_file():
                raise GeneratorError(f"--meshes {self.visual_mesh_dir}: {file} (link {link_name}) not found")
            ET.SubElement(self.asset, "mesh", name=mesh_name, file=file)
            ET.SubElement(body, "geom", {"class": "visual", "mesh": mesh_name})

    def write_primitive(self, body: ET.Element, p: Primitive) -> None:
        contype, conaffinity = CONTACT_BITS[p.group]
        attrs = {"name": p.name, "class": "collision", "type": p.kind,
                 "contype": str(contype), "conaffinity": str(conaffinity)}
        if p.kind == "capsule":
            attrs["fromto"] = fmt_fit(np.concatenate([p.p0, p.p1]))
            attrs["size"] = fmt_fit(p.size)
        else:
            attrs["pos"] = fmt_fit(p.p0)
            attrs["size"] = fmt_fit(p.size)
        ET.SubElement(body, "geom", attrs)

    def add_foot(self, body: ET.Element, link_name: str) -> None:
        side = "left" if link_name.startswith("left") else "right"
        prims, center, half = foot_primitives(side, self.verts(link_name))
        for p in prims:
            self.write_primitive(body, p)
        ET.SubElement(body, "site", name=f"{side}_foot", type="box", pos=fmt_fit(center), size=fmt_fit(half))

    def add_actuators(self, root: ET.Element) -> None:
        act = ET.SubElement(root, "actuator")
        for i, name in enumerate(g1.JOINT_NAMES):
            e = float(g1.EFFORT_LIMIT[i])
            ET.SubElement(act, "motor", name=name, joint=name, gear="1", ctrllimited="true", ctrlrange=fmt([-e, e]))

    def add_sensors(self, root: ET.Element) -> None:
        sen = ET.SubElement(root, "sensor")
        ET.SubElement(sen, "framequat", name="imu_quat", objtype="site", objname=g1.IMU_SITE)
        ET.SubElement(sen, "gyro", name="imu_gyro", site=g1.IMU_SITE)
        ET.SubElement(sen, "accelerometer", name="imu_acc", site=g1.IMU_SITE)
        for side in ("left", "right"):
            ET.SubElement(sen, "touch", name=f"{side}_foot_touch", site=f"{side}_foot")


def scene_xml(robot_file: str) -> ET.Element:
    """The scene: the robot, a flat floor (contype 1, conaffinity 1) and lights."""
    root = ET.Element("mujoco", model="g1_29dof_scene")
    ET.SubElement(root, "include", file=robot_file)
    visual = ET.SubElement(root, "visual")
    ET.SubElement(visual, "headlight", diffuse="0.6 0.6 0.6", ambient="0.3 0.3 0.3")
    ET.SubElement(visual, "global", offwidth="1280", offheight="720")
    asset = ET.SubElement(root, "asset")
    ET.SubElement(asset, "texture", name="grid", type="2d", builtin="checker", width="512", height="512",
                  rgb1="0.2 0.3 0.4", rgb2="0.1 0.2 0.3")
    ET.SubElement(asset, "material", name="grid", texture="grid", texrepeat="1 1", texuniform="true",
                  reflectance="0.1")
    world = ET.SubElement(root, "worldbody")
    ET.SubElement(world, "light", name="sun", pos="0 0 3", dir="0 0 -1", directional="true")
    ET.SubElement(world, "geom", name="floor", type="plane", size="0 0 0.05", material="grid",
                  contype="1", conaffinity="1")
    return root


def to_text(root: ET.Element, header: str) -> str:
    ET.indent(root, space="  ")
    return f"<!-- {header} -->\n" + ET.tostring(root, encoding="unicode") + "\n"


HEADER = "Generated by tools/make_g1_mjcf.py from the official G1 URDF and sdamp/robot/g1.py; do not edit."


def stand_height(robot_text: str) -> float:
    """Pelvis height (m) at which, in the default pose with the pelvis level, the lowest point of
    the feet's collision geoms is at z = 0. Uses MuJoCo forward kinematics."""
    import mujoco

    model = mujoco.MjModel.from_xml_string(robot_text)
    data = mujoco.MjData(model)
    data.qpos[:] = 0.0
    data.qpos[3] = 1.0
    for i, name in enumerate(g1.JOINT_NAMES):
        adr = model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)]
        data.qpos[adr] = g1.DEFAULT_JOINT_POS[i]
    mujoco.mj_kinematics(model, data)
    lowest = math.inf
    for foot in g1.FEET_BODIES:
        bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, foot)
        for gid in range(model.ngeom):
            collides = model.geom_contype[gid] != 0 or model.geom_conaffinity[gid] != 0
            if model.geom_bodyid[gid] != bid or not collides:
                continue
            lowest = min(lowest, _geom_lowest_z(model, data, gid))
    if not math.isfinite(lowest):
        raise GeneratorError("no collision geoms on the feet")
    return -lowest


def _geom_lowest_z(model, data, gid: int) -> float:
    import mujoco

    pos, rot, size = data.geom_xpos[gid], data.geom_xmat[gid].reshape(3, 3), model.geom_size[gid]
    t = model.geom_type[gid]
    if t == mujoco.mjtGeom.mjGEOM_SPHERE:
        return pos[2] - size[0]
    if t == mujoco.mjtGeom.mjGEOM_CAPSULE:
        return pos[2] - abs(rot[2, 2]) * size[1] - size[0]
    if t == mujoco.mjtGeom.mjGEOM_BOX:
        return pos[2] - float(np.abs(rot[2, :]) @ size[:3])
    raise GeneratorError(f"foot geom {gid}: unsupported type {t}")


def add_keyframe(root: ET.Element, height: float) -> None:
    qpos = [0.0, 0.0, height, 1.0, 0.0, 0.0, 0.0] + [float(v) for v in g1.DEFAULT_JOINT_POS]
    key = ET.SubElement(root, "keyframe")
    ET.SubElement(key, "key", name="stand", qpos=fmt(qpos))


def generate(urdf_path: Path, visual_mesh_dir: Path | None = None) -> dict[str, str]:
    """Build the MJCF files in memory. Returns {file name: text}: the robot and scene files, or
    the *_visual variants when ``visual_mesh_dir`` is given."""
    urdf = parse_urdf(urdf_path)
    source = MeshSource(Path(urdf_path).resolve().parent)
    robot_name, scene_name = (ROBOT_VISUAL_FILE, SCENE_VISUAL_FILE) if visual_mesh_dir else (ROBOT_FILE, SCENE_FILE)
    primitive_only = Builder(urdf, source, None).build_robot()
    height = stand_height(to_text(primitive_only, HEADER))
    robot = Builder(urdf, source, Path(visual_mesh_dir).resolve() if visual_mesh_dir else None).build_robot()
    pelvis = robot.find("worldbody/body")
    pelvis.set("pos", fmt([0.0, 0.0, height]))
    add_keyframe(robot, height)
    return {robot_name: to_text(robot, HEADER), scene_name: to_text(scene_xml(robot_name), HEADER)}


_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def same_up_to_rounding(a: str, b: str, rel: float = 1e-9, abs_tol: float = 1e-15) -> bool:
    """True when ``a`` and ``b`` differ only in numbers that agree to ``rel`` (relative) or
    ``abs_tol``. The principal axes and moments of the link inertias come from numpy's
    eigendecomposition, whose last bits depend on the CPU's LAPACK code path (one VM's output
    differed from another's in the 16th-17th significant digit); everything else must match
    exactly."""
    if _NUMBER.sub("#", a) != _NUMBER.sub("#", b):
        return False
    for x, y in zip(_NUMBER.findall(a), _NUMBER.findall(b)):
        fx, fy = float(x), float(y)
        if abs(fx - fy) > max(abs_tol, rel * max(abs(fx), abs(fy))):
            return False
    return True


def check(files: dict[str, str], out_dir: Path) -> list[str]:
    """Names and diff summaries of files in ``out_dir`` that differ from ``files``."""
    problems = []
    for name, text in files.items():
        path = out_dir / name
        if not path.is_file():
            problems.append(f"{path}: missing")
            continue
        old = path.read_text()
        if old != text and not same_up_to_rounding(old, text):
            diff = list(difflib.unified_diff(old.splitlines(), text.splitlines(), str(path), "generated",
                                             n=0, lineterm=""))
            body = diff[2:]
            removed = sum(1 for line in body if line.startswith("-"))
            added = sum(1 for line in body if line.startswith("+"))
            problems.append(f"{path}: differs from the generator output (-{removed} +{added} lines)\n"
                            + "\n".join(diff[:20]))
    return problems


def default_urdf() -> Path:
    env = os.environ.get("SDAMP_G1_URDF")
    return Path(env) if env else DEFAULT_URDF


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--urdf", type=Path, default=None, help="official URDF (default: $SDAMP_G1_URDF or ../shared/...)")
    ap.add_argument("--out", type=Path, default=ASSET_DIR, help="output folder (default assets/g1)")
    ap.add_argument("--meshes", type=Path, default=None, help="STL folder: also write *_visual.xml with the meshes")
    ap.add_argument("--check", action="store_true", help="exit 1 if the committed files differ from the output")
    args = ap.parse_args(argv)
    urdf = args.urdf or default_urdf()
    try:
        if args.meshes is not None and not args.meshes.is_dir():
            raise GeneratorError(f"--meshes {args.meshes}: not a folder")
        files = generate(urdf)
        if args.check:
            problems = check(files, args.out)
            if problems:
                print("stale MJCF (run python tools/make_g1_mjcf.py):\n" + "\n".join(problems), file=sys.stderr)
                return 1
            print(f"{args.out}: {', '.join(files)} up to date")
            return 0
        if args.meshes is not None:
            files.update(generate(urdf, args.meshes))
    except GeneratorError as e:
        print(f"make_g1_mjcf: error: {e}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        (args.out / name).write_text(text)
        print(f"wrote {args.out / name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
