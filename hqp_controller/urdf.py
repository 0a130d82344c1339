"""URDF reading without ROS: joints, origins, mesh files and the collision geometry of a link.

Used by ``hqp_controller.robot_description`` (the arm's facts and capsules) and by the MuJoCo
model (``ur10_sim_bridge.model``).
"""

from dataclasses import dataclass
import math
import os
import struct
from typing import Dict, List, Optional, Sequence
import xml.etree.ElementTree as ElementTree

import example_robot_data
import numpy as np

#: Mesh URIs of example-robot-data's URDFs start so.
ERD_PREFIX = 'package://example-robot-data/robots/'
# A file of example-robot-data, to find its robots/ folder.
_ERD_PROBE = 'ur_description/urdf/ur10_robot.urdf'


@dataclass(frozen=True)
class UrdfJoint:
    """One joint of a URDF.

    Attributes:
        name: joint name.
        kind: URDF type, e.g. ``revolute`` or ``fixed``.
        parent: parent link.
        child: child link.
        origin: (4, 4) pose of the child frame in the parent frame, m.
        axis: (3,) joint axis in the child frame.
        lower: lower position limit, rad.
        upper: upper position limit, rad.
        effort: torque limit, N m.
        velocity: speed limit, rad/s.
    """

    name: str
    kind: str
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray
    lower: float
    upper: float
    effort: float
    velocity: float


def rpy_matrix(rpy: Sequence[float]) -> np.ndarray:
    """Return the (3, 3) rotation of URDF roll-pitch-yaw angles (rad): Rz(y) Ry(p) Rx(r)."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), \
        math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def origin_pose(element: Optional[ElementTree.Element]) -> np.ndarray:
    """Return the (4, 4) transform of a URDF ``<origin>`` (identity if absent)."""
    pose = np.eye(4)
    if element is not None:
        pose[:3, :3] = rpy_matrix(element.get('rpy', '0 0 0').split())
        pose[:3, 3] = [float(v) for v in element.get('xyz', '0 0 0').split()]
    return pose


def parse_joints(text: str) -> List[UrdfJoint]:
    """Return the joints of a URDF (XML text) in document order."""
    joints = []
    for element in ElementTree.fromstring(text).findall('joint'):
        limit = element.find('limit')
        limits = limit.attrib if limit is not None else {}
        axis = element.find('axis')
        joints.append(UrdfJoint(
            name=element.get('name'), kind=element.get('type'),
            parent=element.find('parent').get('link'), child=element.find('child').get('link'),
            origin=origin_pose(element.find('origin')),
            axis=np.array([float(v) for v in (axis.get('xyz') if axis is not None
                                              else '1 0 0').split()]),
            lower=float(limits.get('lower', 0.0)), upper=float(limits.get('upper', 0.0)),
            effort=float(limits.get('effort', 0.0)),
            velocity=float(limits.get('velocity', 0.0))))
    return joints


def read_stl(path: str) -> np.ndarray:
    """Return the (3 T, 3) vertices of the T triangles of a binary or ASCII STL file, m."""
    with open(path, 'rb') as stream:
        data = stream.read()
    count = struct.unpack('<I', data[80:84])[0] if len(data) >= 84 else -1
    if 84 + 50 * count == len(data):
        record = np.dtype([('normal', '<3f4'), ('vertices', '<9f4'), ('attribute', '<u2')])
        return np.frombuffer(data[84:], dtype=record)['vertices'].reshape(-1, 3).astype(float)
    lines = data.decode(errors='replace').splitlines()
    vertices = [[float(v) for v in line.split()[1:4]] for line in lines
                if line.strip().startswith('vertex')]
    if not vertices:
        raise ValueError(f'{path}: no vertices (not an STL file?)')
    return np.array(vertices)


def erd_robots_dir() -> str:
    """Return example-robot-data's ``robots`` folder."""
    return example_robot_data.getModelPath(_ERD_PROBE)


def resolve_uri(uri: str, urdf_path: str) -> str:
    """Resolve a mesh URI of the URDF at ``urdf_path`` to a file path.

    ``package://example-robot-data/robots/...`` resolves into example-robot-data; another
    ``package://NAME/rest`` to the nearest folder NAME above the URDF; ``file://`` and absolute
    paths as they are; a relative path from the URDF's folder.

    Raises:
        ValueError: when the file does not exist.
    """
    if uri.startswith(ERD_PREFIX):
        path = os.path.join(erd_robots_dir(), uri[len(ERD_PREFIX):])
    elif uri.startswith('package://'):
        package, _, rest = uri[len('package://'):].partition('/')
        folder = os.path.dirname(os.path.abspath(urdf_path))
        path = ''
        while True:
            if os.path.basename(folder) == package:
                path = os.path.join(folder, rest)
                break
            parent = os.path.dirname(folder)
            if parent == folder:
                break
            folder = parent
    elif uri.startswith('file://'):
        path = uri[len('file://'):]
    else:
        path = os.path.join(os.path.dirname(os.path.abspath(urdf_path)), uri)
    if not path or not os.path.isfile(path):
        raise ValueError(f'mesh {uri!r} of {urdf_path} not found')
    return path


def _box_corners(size: Sequence[float]) -> np.ndarray:
    half = 0.5 * np.asarray(size, dtype=float)
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
    return signs * half


# The 12 triangles of a box's faces, as indices into ``_box_corners`` (bit 2: x, 1: y, 0: z).
_BOX_TRIANGLES = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                           [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])


def link_triangles(text: str, urdf_path: str, link_name: str,
                   moving: Sequence[str]) -> np.ndarray:
    """Collision triangles of a link and of the links carried by it, in the link's frame.

    Args:
        text: URDF XML.
        urdf_path: the URDF file, to resolve mesh URIs.
        link_name: the link.
        moving: links that are their own bodies (their geometry is not merged into a parent).

    Returns:
        (T, 3, 3) triangles, m: the mesh triangles and the faces of boxes.
    """
    root = ElementTree.fromstring(text)
    links = {link.get('name'): link for link in root.findall('link')}
    by_parent: Dict[str, List[UrdfJoint]] = {}
    for joint in parse_joints(text):
        by_parent.setdefault(joint.parent, []).append(joint)
    pending = [(link_name, np.eye(4))]
    found = []
    while pending:
        name, pose = pending.pop()
        for collision in links[name].findall('collision'):
            geom_pose = pose @ origin_pose(collision.find('origin'))
            geometry = collision.find('geometry')
            mesh, box = geometry.find('mesh'), geometry.find('box')
            if mesh is not None:
                local = read_stl(resolve_uri(mesh.get('filename'), urdf_path))
                scale = np.array([float(v) for v in mesh.get('scale', '1 1 1').split()])
                local = local * scale
            elif box is not None:
                corners = _box_corners([float(v) for v in box.get('size').split()])
                local = corners[_BOX_TRIANGLES].reshape(-1, 3)
            else:
                raise ValueError(f'link {name}: only mesh and box collisions can be fitted')
            found.append(local @ geom_pose[:3, :3].T + geom_pose[:3, 3])
        for joint in by_parent.get(name, []):
            if joint.child not in moving:
                pending.append((joint.child, pose @ joint.origin))
    if not found:
        raise ValueError(f'link {link_name} has no collision geometry to fit a capsule to')
    return np.concatenate(found).reshape(-1, 3, 3)


def link_vertices(text: str, urdf_path: str, link_name: str,
                  moving: Sequence[str]) -> np.ndarray:
    """Return the (V, 3) vertices, m, of ``link_triangles`` (its arguments), once per triangle."""
    return link_triangles(text, urdf_path, link_name, moving).reshape(-1, 3)
