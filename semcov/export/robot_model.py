"""Robot models for ROS 2 viewers: URDF text per robot, the static transforms of its links, its stance.

Frames follow REP 105 / REP 103 per robot R (its ROS name): `map` -> `R/odom` -> `R/base_link`,
x forward, y left, z up, metres. Every link of a robot's URDF is renamed `R/<link>` so that the
TF tree of several robots of one model stays apart (as a `frame_prefix` of robot_state_publisher
does), and the URDF's root is `R/base_link`.

  quadruped  the shipped model `dynamics/models/<motion.model>` (default quadruped.urdf): its
             root link `trunk` becomes the child of a fixed joint from `R/base_link` at the
             identity, so base_link is the trunk's frame. The legs stand in the model's standing
             posture (`dynamics.quadruped.NOMINAL`: hip abduction, hip flexion, knee); each
             joint's transform at that posture is static (`static_transforms`), since a run
             records no joint trajectories.
  uav        a quadrotor generated from the robot's motion limits (`arm_length_m`, default 0.15 m,
             Drake's QuadrotorPlant): a 0.1 x 0.1 x 0.05 m body, four arms along the diagonals and
             a rotor disc at each arm's end, all fixed joints.
  other      a 0.4 x 0.3 x 0.2 m box standing on the ground (base_link at the box's centre).

Stance: the quadruped's base_link stands `stance_height_m` above the ground under its feet (the
mean of the four foothold heights), the height at which the standing posture's foot points touch
that plane, as `dynamics.quadruped.QuadrupedModel.body_frame` places the trunk.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from semcov.core.errors import SemcovError

OTHER_BOX_M = (0.4, 0.3, 0.2)
UAV_BODY_M = (0.1, 0.1, 0.05)
UAV_ROTOR_RADIUS_M = 0.06


@dataclass(frozen=True)
class Joint:
    """One URDF joint: names of parent and child link, type, origin (xyz m, rpy rad), axis."""

    name: str
    kind: str
    parent: str
    child: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    axis: tuple[float, float, float]


def models_dir() -> Path:
    """dynamics/models, where the shipped URDF files live."""
    from dynamics.quadruped import MODELS

    return Path(MODELS)


def _floats(text: str | None, n: int, default: float, where: str) -> tuple[float, ...]:
    if text is None:
        return (default,) * n
    try:
        vals = tuple(float(v) for v in text.split())
    except ValueError:
        vals = ()
    if len(vals) != n:
        raise SemcovError(f"export: URDF {where}: expected {n} numbers, got {text!r}")
    return vals


def parse_joints(urdf: str) -> tuple[str, list[Joint]]:
    """(root link name, joints in file order) of a URDF document."""
    try:
        root = ET.fromstring(urdf)
    except ET.ParseError as e:
        raise SemcovError(f"export: URDF is not well-formed XML: {e}") from None
    links = [el.get("name") for el in root.findall("link")]
    joints = []
    for el in root.findall("joint"):
        name = el.get("name") or ""
        parent, child = el.find("parent"), el.find("child")
        if parent is None or child is None:
            raise SemcovError(f"export: URDF joint {name!r} lacks its parent or child link")
        origin = el.find("origin")
        axis = el.find("axis")
        joints.append(Joint(name, el.get("type") or "fixed", parent.get("link") or "", child.get("link") or "",
                            _floats(origin.get("xyz") if origin is not None else None, 3, 0.0, f"joint {name} origin xyz"),  # type: ignore[arg-type]
                            _floats(origin.get("rpy") if origin is not None else None, 3, 0.0, f"joint {name} origin rpy"),  # type: ignore[arg-type]
                            _floats(axis.get("xyz") if axis is not None else "1 0 0", 3, 0.0, f"joint {name} axis")))  # type: ignore[arg-type]
    children = {j.child for j in joints}
    roots = [n for n in links if n not in children]
    if len(roots) != 1:
        raise SemcovError(f"export: URDF must have exactly one root link, found {roots}")
    return str(roots[0]), joints


def rotation(rpy: tuple[float, float, float]) -> np.ndarray:
    """3x3 rotation of URDF roll-pitch-yaw (fixed axes x, then y, then z): Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def axis_rotation(axis: tuple[float, float, float], angle: float) -> np.ndarray:
    """3x3 rotation by `angle` rad about the unit vector of `axis` (Rodrigues)."""
    a = np.asarray(axis, dtype=np.float64)
    norm = float(np.linalg.norm(a))
    if norm == 0.0:
        return np.eye(3)
    x, y, z = a / norm
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


def quaternion(rot: np.ndarray) -> dict[str, float]:
    """geometry_msgs/Quaternion (x, y, z, w; w >= 0) of a 3x3 rotation matrix."""
    m = rot
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        w, x, y, z = 0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        w, x, y, z = (m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        w, x, y, z = (m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        w, x, y, z = (m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s
    if w < 0:
        w, x, y, z = -w, -x, -y, -z
    return {"x": float(x), "y": float(y), "z": float(z), "w": float(w)}


def nominal_angle(joint: Joint) -> float:
    """The standing posture's angle (rad) of a quadruped joint, by the name's part (hip, thigh,
    calf: `dynamics.quadruped.NOMINAL`); 0 for any other joint."""
    from dynamics.quadruped import NOMINAL

    if joint.kind not in ("revolute", "continuous"):
        return 0.0
    for part, q in zip(("_hip_joint", "_thigh_joint", "_calf_joint"), NOMINAL):
        if joint.name.endswith(part):
            return float(q)
    return 0.0


def joint_transform(joint: Joint, angle: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(rotation 3x3, translation m) of the child link in the parent link's frame at `angle`."""
    rot = rotation(joint.rpy)
    if joint.kind in ("revolute", "continuous"):
        rot = rot @ axis_rotation(joint.axis, angle)
    return rot, np.asarray(joint.xyz, dtype=np.float64)


@lru_cache(maxsize=8)
def quadruped_urdf_text(model: str = "quadruped.urdf") -> str:
    """The shipped URDF file `dynamics/models/<model>` as text."""
    path = models_dir() / model
    if not path.is_file() or path.resolve().parent != models_dir().resolve():
        raise SemcovError(f"export: robot model {model!r} is not a file in {models_dir()}")
    return path.read_text()


def stance_height_m(model: str = "quadruped.urdf") -> float:
    """How far (m) the quadruped's trunk origin stands above the plane of its feet in the standing
    posture: minus the mean trunk-frame z of the foot links (the URDF's `*_foot` leaves)."""
    root, joints = parse_joints(quadruped_urdf_text(model))
    feet = foot_points(root, joints)
    if len(feet) == 0:
        raise SemcovError(f"export: robot model {model!r} has no *_foot links")
    return float(-feet[:, 2].mean())


def foot_points(root: str, joints: list[Joint]) -> np.ndarray:
    """(K, 3) trunk-frame positions (m) of the links named `*_foot` in the standing posture."""
    pose = {root: (np.eye(3), np.zeros(3))}
    pending = list(joints)
    while pending:
        progressed = False
        for j in list(pending):
            if j.parent in pose:
                rp, tp = pose[j.parent]
                rj, tj = joint_transform(j, nominal_angle(j))
                pose[j.child] = (rp @ rj, tp + rp @ tj)
                pending.remove(j)
                progressed = True
        if not progressed:
            raise SemcovError(f"export: URDF joints {[j.name for j in pending]} do not hang from the root link {root!r}")
    return np.array([t for name, (_, t) in pose.items() if name.endswith("_foot")], dtype=np.float64).reshape(-1, 3)


def _prefixed(urdf: str, prefix: str, robot_name: str) -> str:
    """The URDF with every link renamed `prefix/<link>` and a root link `prefix/base_link` joined
    to the old root by a fixed joint at the identity."""
    root_link, _ = parse_joints(urdf)
    root = ET.fromstring(urdf)
    root.set("name", robot_name)
    for el in root.iter():
        if el.tag == "link" and el.get("name"):
            el.set("name", f"{prefix}/{el.get('name')}")
        elif el.tag == "joint" and el.get("name"):
            el.set("name", f"{prefix}/{el.get('name')}")
        elif el.tag in ("parent", "child") and el.get("link"):
            el.set("link", f"{prefix}/{el.get('link')}")
    if root_link != "base_link":
        base = ET.Element("link", {"name": f"{prefix}/base_link"})
        joint = ET.Element("joint", {"name": f"{prefix}/base_link_to_{root_link}", "type": "fixed"})
        ET.SubElement(joint, "parent", {"link": f"{prefix}/base_link"})
        ET.SubElement(joint, "child", {"link": f"{prefix}/{root_link}"})
        ET.SubElement(joint, "origin", {"xyz": "0 0 0", "rpy": "0 0 0"})
        root.insert(0, joint)
        root.insert(0, base)
    return '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def uav_urdf(arm_length_m: float) -> str:
    """A quadrotor URDF (root `base_link`, fixed joints) with rotors at `arm_length_m` from the centre."""
    if not math.isfinite(arm_length_m) or arm_length_m <= 0:
        raise SemcovError(f"export: a UAV's motion.arm_length_m must be a positive number of metres, got {arm_length_m!r}")
    bx, by, bz = UAV_BODY_M
    parts = ['<robot name="semcov_uav">',
             f'  <link name="base_link"><visual><geometry><box size="{bx} {by} {bz}"/></geometry></visual></link>']
    for k, (name, ang) in enumerate((("front_left", 45), ("rear_left", 135), ("rear_right", 225), ("front_right", 315))):
        a = math.radians(ang)
        x, y = arm_length_m * math.cos(a), arm_length_m * math.sin(a)
        parts += [
            f'  <link name="arm_{name}"><visual><origin xyz="{x / 2:.4f} {y / 2:.4f} 0" rpy="0 0 {a:.4f}"/>'
            f'<geometry><box size="{arm_length_m:.4f} 0.015 0.01"/></geometry></visual></link>',
            f'  <joint name="arm_{name}_fixed" type="fixed"><parent link="base_link"/><child link="arm_{name}"/>'
            '<origin xyz="0 0 0" rpy="0 0 0"/></joint>',
            f'  <link name="rotor_{name}"><visual><geometry><cylinder radius="{UAV_ROTOR_RADIUS_M}" length="0.005"/>'
            '</geometry></visual></link>',
            f'  <joint name="rotor_{name}_fixed" type="fixed"><parent link="arm_{name}"/><child link="rotor_{name}"/>'
            f'<origin xyz="{x:.4f} {y:.4f} 0.01" rpy="0 0 0"/></joint>',
        ]
        del k
    parts.append("</robot>")
    return "\n".join(parts) + "\n"


def other_urdf() -> str:
    """A box robot (root `base_link` at the box's centre) for platforms without a model."""
    x, y, z = OTHER_BOX_M
    return f'<robot name="semcov_robot">\n  <link name="base_link"><visual><geometry><box size="{x} {y} {z}"/></geometry></visual></link>\n</robot>\n'


def robot_urdf(prefix: str, platform: str, motion: dict[str, Any] | None) -> str:
    """The URDF of one robot, links prefixed with its ROS name `prefix` (see the module docstring)."""
    motion = motion or {}
    if platform == "quadruped":
        text = quadruped_urdf_text(str(motion.get("model", "quadruped.urdf")))
    elif platform == "uav":
        text = uav_urdf(float(motion.get("arm_length_m", 0.15)))
    else:
        text = other_urdf()
    return _prefixed(text, prefix, prefix)


def static_transforms(prefix: str, urdf: str, platform: str) -> list[tuple[str, str, np.ndarray, np.ndarray]]:
    """(parent frame, child frame, rotation 3x3, translation m) of every joint of a prefixed URDF
    (from `robot_urdf`), movable joints at the standing posture for a quadruped (else 0)."""
    _, joints = parse_joints(urdf)
    out = []
    for j in joints:
        angle = nominal_angle(j) if platform == "quadruped" else 0.0
        rot, xyz = joint_transform(j, angle)
        out.append((j.parent, j.child, rot, xyz))
    del prefix
    return out


def base_height_m(platform: str, motion: dict[str, Any] | None) -> float:
    """Height (m) of a ground robot's base_link above the ground it stands on: the quadruped's
    stance height, half the box of platform "other"; 0 for a UAV (its trajectory is its base)."""
    if platform == "quadruped":
        return stance_height_m(str((motion or {}).get("model", "quadruped.urdf")))
    if platform == "uav":
        return 0.0
    return OTHER_BOX_M[2] / 2
