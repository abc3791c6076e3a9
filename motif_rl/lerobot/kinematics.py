"""Forward kinematics from a URDF (numpy only): the TCP pose of a data-only robot whose dataset
has joint positions but no end-effector pose.

Follows the joint chain from the URDF's root link to ``tcp_link``; revolute/continuous joints
rotate about their axis, prismatic joints slide along it, fixed joints only carry their origin.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

MOVABLE = ("revolute", "continuous", "prismatic")


@dataclass(frozen=True)
class Joint:
    name: str
    kind: str
    parent: str
    child: str
    origin: np.ndarray  # (4, 4) parent -> joint frame at q = 0
    axis: np.ndarray  # (3,) in the joint frame


def _origin(el) -> np.ndarray:
    T = np.eye(4)
    if el is not None:
        xyz = [float(v) for v in el.get("xyz", "0 0 0").split()]
        rpy = [float(v) for v in el.get("rpy", "0 0 0").split()]
        T[:3, :3] = Rotation.from_euler("xyz", rpy).as_matrix()
        T[:3, 3] = xyz
    return T


class UrdfChain:
    """The joints from the root link to ``tcp_link`` of ``urdf``; :meth:`tcp_pose` maps joint
    positions to the TCP pose in the root (base) frame."""

    def __init__(self, urdf: str | Path, tcp_link: str):
        path = Path(urdf)
        try:
            root = ET.parse(path).getroot()
        except (OSError, ET.ParseError) as err:
            raise ValueError(f"cannot read URDF {path}: {err}") from None
        joints = {}
        for el in root.findall("joint"):
            parent, child = el.find("parent"), el.find("child")
            if parent is None or child is None:
                continue
            axis = el.find("axis")
            joints[child.get("link")] = Joint(
                name=el.get("name"),
                kind=el.get("type", "fixed"),
                parent=parent.get("link"),
                child=child.get("link"),
                origin=_origin(el.find("origin")),
                axis=np.array(
                    [float(v) for v in (axis.get("xyz") if axis is not None else "1 0 0").split()]
                ),
            )
        links = {el.get("name") for el in root.findall("link")}
        if tcp_link not in links:
            raise ValueError(
                f"URDF {path} has no link {tcp_link!r}; its links: {', '.join(sorted(links))}"
            )
        chain, link = [], tcp_link
        while link in joints:
            chain.append(joints[link])
            link = joints[link].parent
        self.chain = chain[::-1]
        self.joint_names = [j.name for j in self.chain if j.kind in MOVABLE]

    def tcp_pose(self, qpos: np.ndarray, names: list[str] | None = None) -> np.ndarray:
        """(N, J) joint positions -> (N, 7) TCP poses [x, y, z, qw, qx, qy, qz].

        names: the qpos columns' joint names (matched to the chain's); without them the first
        ``len(chain joints)`` columns are taken in chain order.
        """
        qpos = np.asarray(qpos, dtype=np.float64)
        need = self.joint_names
        if names and all(n in names for n in need):
            cols = [names.index(n) for n in need]
        else:
            if qpos.shape[1] < len(need):
                raise ValueError(
                    f"the URDF chain has {len(need)} movable joints ({', '.join(need)}), the "
                    f"joint positions only {qpos.shape[1]} columns"
                )
            cols = list(range(len(need)))
        q = qpos[:, cols]
        T = np.broadcast_to(np.eye(4), (len(qpos), 4, 4)).copy()
        k = 0
        for j in self.chain:
            T = T @ j.origin
            if j.kind in MOVABLE:
                M = np.broadcast_to(np.eye(4), (len(qpos), 4, 4)).copy()
                if j.kind == "prismatic":
                    M[:, :3, 3] = q[:, k : k + 1] * j.axis
                else:
                    M[:, :3, :3] = Rotation.from_rotvec(q[:, k : k + 1] * j.axis).as_matrix()
                T = T @ M
                k += 1
        xyzw = Rotation.from_matrix(T[:, :3, :3]).as_quat()
        wxyz = np.concatenate((xyzw[:, 3:], xyzw[:, :3]), -1)
        wxyz *= np.where(wxyz[:, :1] < 0, -1.0, 1.0)  # qw >= 0: one sign per rotation
        return np.concatenate((T[:, :3, 3], wxyz), -1).astype(np.float32)
