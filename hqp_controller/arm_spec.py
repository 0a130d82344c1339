"""The arm of a URDF as MuJoCo bodies: links, collision meshes, hinges, motors and inertias.

The one translation of a ``RobotDescription``'s URDF into MjSpec elements, shared by the
simulation (``ur10_sim_bridge.model`` puts it on its pedestal among the obstacles) and by the
controller's ``self_avoidance`` task (the same collision hulls, compiled alone), so that a pair
the controller keeps apart is exactly a pair the sim checks. The URDF's kinematic tree, joint
ranges, efforts and inertias are read with ElementTree; collision meshes are the
``collision/*.stl`` files (MuJoCo cannot read the ``.dae`` visual meshes). Fixed joints
(``ee_link``, ``tool0``, ``base``), and joints the description does not control (the Panda's
fingers, held closed), become sites and geoms of their parent body, their masses merged into
its inertia, so the tool site is exactly Pinocchio's tool frame. MuJoCo is used here as a
geometry library: nothing in this module steps a simulation. A link with several capsules (the
UR5's and UR3's upper arms) collides as the convex pieces they hold (``capsules.capsule_pieces``)
instead of the hull of its whole mesh, which would stick out of them: every hull MuJoCo collides
lies inside a control capsule.
"""

from dataclasses import replace
from typing import Dict, List, Optional, Tuple
import xml.etree.ElementTree as ElementTree

from hqp_controller import urdf
from hqp_controller.capsules import capsule_pieces
from hqp_controller.robot_description import RobotDescription
from hqp_controller.urdf import UrdfJoint
import mujoco
import numpy as np


def robot_bodies(description: RobotDescription) -> Tuple[str, ...]:
    """Return the robot's bodies in chain order: the base, then each controlled joint's link."""
    children = {joint.name: joint.child for joint in parse_joints(description.urdf_text())}
    return (description.base_frame,) + tuple(children[name] for name in description.joint_names)


def _rpy_quaternion(rpy: np.ndarray) -> np.ndarray:
    """Return the (4,) w-x-y-z quaternion of URDF roll-pitch-yaw (rad): Rz(y) Ry(p) Rx(r)."""
    half = 0.5 * np.asarray(rpy, dtype=float)
    cr, cp, cy = np.cos(half)
    sr, sp, sy = np.sin(half)
    return np.array([cr * cp * cy + sr * sp * sy,
                     sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy,
                     cr * cp * sy - sr * sp * cy])


def _pose_matrix(xyz: np.ndarray, rpy: np.ndarray) -> np.ndarray:
    """Return the (4, 4) homogeneous transform of a URDF origin (xyz m, rpy rad)."""
    rotation = np.zeros(9)
    mujoco.mju_quat2Mat(rotation, _rpy_quaternion(rpy))
    pose = np.eye(4)
    pose[:3, :3] = rotation.reshape(3, 3)
    pose[:3, 3] = xyz
    return pose


def _matrix_quaternion(pose: np.ndarray) -> np.ndarray:
    """Return the (4,) w-x-y-z quaternion of the rotation part of a (4, 4) transform."""
    quaternion = np.zeros(4)
    mujoco.mju_mat2Quat(quaternion, np.ascontiguousarray(pose[:3, :3]).reshape(-1))
    return quaternion


def _origin(element: Optional[ElementTree.Element]) -> np.ndarray:
    """Return the (4, 4) transform of a URDF ``<origin>`` element (identity if absent)."""
    if element is None:
        return np.eye(4)
    xyz = np.array([float(v) for v in element.get('xyz', '0 0 0').split()])
    rpy = np.array([float(v) for v in element.get('rpy', '0 0 0').split()])
    return _pose_matrix(xyz, rpy)


def parse_joints(text: str) -> List[UrdfJoint]:
    """Parse the joints of a URDF, their origins computed with MuJoCo's quaternion maths.

    Args:
        text: URDF XML.

    Returns:
        The joints in document order.
    """
    return [replace(joint, origin=_origin(element.find('origin')))
            for joint, element in zip(urdf.parse_joints(text),
                                      ElementTree.fromstring(text).findall('joint'))]


#: A link's mass (kg), centre of mass (3,) m and inertia about it (3, 3) kg m^2 in its body.
Inertia = Tuple[float, np.ndarray, np.ndarray]


def _merged_inertia(parts: List[Inertia]) -> Inertia:
    """Combine rigidly joined masses (parallel-axis theorem)."""
    mass = sum(part[0] for part in parts)
    center = sum(part[0] * part[1] for part in parts) / mass
    inertia = np.zeros((3, 3))
    for part_mass, part_center, part_inertia in parts:
        offset = part_center - center
        inertia += part_inertia + part_mass * (offset @ offset * np.eye(3)
                                               - np.outer(offset, offset))
    return mass, center, inertia


def _add_pieces(spec: mujoco.MjSpec, body: mujoco.MjsBody, description: RobotDescription,
                moving: List[str], bits: Tuple[int, int]) -> None:
    """Add the collision pieces of ``body``'s link (its own frame), one per capsule."""
    name = body.name
    triangles = urdf.link_triangles(description.urdf_text(), description.urdf_path, name, moving)
    segments = [segment for segment in description.segments if segment.frame == name]
    for index, corners in enumerate(capsule_pieces(triangles, segments)):
        mesh_name = f'{name}_piece_{index}'
        spec.add_mesh(name=mesh_name, uservert=corners.reshape(-1).tolist())
        body.add_geom(name=f'{name}_collision_{index}', type=mujoco.mjtGeom.mjGEOM_MESH,
                      meshname=mesh_name, contype=bits[0], conaffinity=bits[1], group=2,
                      rgba=[0.7, 0.7, 0.75, 1.0], density=0.0)


def _add_link(spec: mujoco.MjSpec, body: mujoco.MjsBody, link: ElementTree.Element,
              pose: np.ndarray, description: RobotDescription,
              bits: Tuple[int, int], collisions: bool = True) -> Optional[Inertia]:
    """Add a link's inertia (if it has mass), collision geoms and a site to ``body``.

    Args:
        spec: the spec, for meshes.
        body: the MuJoCo body the link is rigidly attached to.
        link: the URDF ``<link>`` element.
        pose: (4, 4) pose of the link frame in ``body``'s frame, m.
        description: the robot, to resolve mesh files.
        bits: contype and conaffinity of the collision geoms.
        collisions: add the URDF's collision geoms (not for a body collided as pieces).

    Returns:
        The link's inertia in ``body``'s frame when it has mass and is not the body's own
        link (``pose`` not the identity): the caller merges it into the body's; else None.
    """
    name = link.get('name')
    body.add_site(name=name, pos=pose[:3, 3], quat=_matrix_quaternion(pose), size=[0.005],
                  group=4)
    inertial = link.find('inertial')
    carried = None
    if inertial is not None and float(inertial.find('mass').get('value')) > 0.0:
        frame = _origin(inertial.find('origin'))
        inertia = inertial.find('inertia').attrib
        moments = [float(inertia[key]) for key in ('ixx', 'iyy', 'izz', 'ixy', 'ixz', 'iyz')]
        if np.allclose(pose, np.eye(4)):
            body.mass = float(inertial.find('mass').get('value'))
            body.ipos = frame[:3, 3]
            body.iquat = _matrix_quaternion(frame)
            body.fullinertia = moments
            body.explicitinertial = True
        else:
            local = np.array([[moments[0], moments[3], moments[4]],
                              [moments[3], moments[1], moments[5]],
                              [moments[4], moments[5], moments[2]]])
            in_body = pose @ frame
            rotation = in_body[:3, :3]
            carried = (float(inertial.find('mass').get('value')), in_body[:3, 3],
                       rotation @ local @ rotation.T)
    for index, collision in enumerate(link.findall('collision') if collisions else ()):
        geom_pose = pose @ _origin(collision.find('origin'))
        geometry = collision.find('geometry')
        geom = body.add_geom(name=f'{name}_collision_{index}', pos=geom_pose[:3, 3],
                             quat=_matrix_quaternion(geom_pose), contype=bits[0],
                             conaffinity=bits[1], group=2,
                             rgba=[0.7, 0.7, 0.75, 1.0], density=0.0)
        mesh, box = geometry.find('mesh'), geometry.find('box')
        if mesh is not None:
            mesh_name = f'{name}_mesh_{index}'
            spec.add_mesh(name=mesh_name, file=description.mesh_file(mesh.get('filename')))
            geom.type = mujoco.mjtGeom.mjGEOM_MESH
            geom.meshname = mesh_name
        elif box is not None:
            geom.type = mujoco.mjtGeom.mjGEOM_BOX
            geom.size = 0.5 * np.array([float(v) for v in box.get('size').split()])
        else:
            raise ValueError(f'link {name}: unsupported collision geometry')
    return carried


def _own_inertia(body: mujoco.MjsBody) -> List[Inertia]:
    """Return the inertia ``_add_link`` set on ``body`` from its own link, if any."""
    if not body.mass > 0.0:
        return []
    rotation = np.zeros(9)
    mujoco.mju_quat2Mat(rotation, np.array(body.iquat, dtype=float))
    rotation = rotation.reshape(3, 3)
    ixx, iyy, izz, ixy, ixz, iyz = body.fullinertia
    local = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    return [(float(body.mass), np.array(body.ipos, dtype=float), rotation @ local @ rotation.T)]


def _add_hinge(spec: mujoco.MjSpec, body: mujoco.MjsBody, joint: UrdfJoint,
               pose: np.ndarray) -> mujoco.MjsBody:
    """Add ``joint``'s child body at ``pose`` (4, 4) in ``body``, its hinge and its motor.

    Raises:
        ValueError: the joint is not revolute.
    """
    if joint.kind != 'revolute':
        raise ValueError(f'joint {joint.name}: unsupported type {joint.kind}')
    child = body.add_body(name=joint.child, pos=pose[:3, 3], quat=_matrix_quaternion(pose))
    child.add_joint(name=joint.name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=joint.axis,
                    range=[joint.lower, joint.upper], limited=mujoco.mjtLimited.mjLIMITED_TRUE)
    actuator = spec.add_actuator(name=joint.name, target=joint.name,
                                 trntype=mujoco.mjtTrn.mjTRN_JOINT,
                                 ctrlrange=[-joint.effort, joint.effort],
                                 ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE)
    actuator.set_to_motor()
    return child


def add_arm(spec: mujoco.MjSpec, base: mujoco.MjsBody, description: RobotDescription,
            contype: int, conaffinity: int) -> None:
    """Add the arm's links below ``base`` (the description's base frame, already in ``spec``).

    Args:
        spec: the spec to add bodies, joints, meshes and motors (control range: the URDF
            effort, N m) to.
        base: the body of the base frame.
        description: the arm.
        contype: contype of every collision geom of the arm.
        conaffinity: their conaffinity.
    """
    text = description.urdf_text()
    links = {link.get('name'): link for link in ElementTree.fromstring(text).findall('link')}
    joints = parse_joints(text)
    by_parent: Dict[str, List[UrdfJoint]] = {}
    for joint in joints:
        by_parent.setdefault(joint.parent, []).append(joint)

    # Depth-first walk: (body, pose of the link in that body, link name).
    pending: List[Tuple[mujoco.MjsBody, np.ndarray, str]] = [
        (base, np.eye(4), description.base_frame)]
    carried: Dict[str, Tuple[mujoco.MjsBody, List[Inertia]]] = {}
    counts: Dict[str, int] = {}
    for segment in description.segments:
        counts[segment.frame] = counts.get(segment.frame, 0) + 1
    in_pieces = {frame for frame, count in counts.items() if count > 1}
    moving = [joint.child for joint in joints if joint.name in description.joint_names]
    while pending:
        body, pose, link_name = pending.pop(0)
        whole = body.name not in in_pieces
        inertia = _add_link(spec, body, links[link_name], pose, description,
                            (contype, conaffinity), collisions=whole)
        if not whole and link_name == body.name:
            _add_pieces(spec, body, description, moving, (contype, conaffinity))
        if inertia is not None:
            carried.setdefault(body.name, (body, []))[1].append(inertia)
        for joint in by_parent.get(link_name, []):
            child_pose = pose @ joint.origin
            if joint.kind == 'fixed' or joint.name not in description.joint_names:
                pending.append((body, child_pose, joint.child))
                continue
            child = _add_hinge(spec, body, joint, child_pose)
            pending.insert(0, (child, np.eye(4), joint.child))
    for body, parts in carried.values():
        mass, center, inertia = _merged_inertia(_own_inertia(body) + parts)
        body.mass, body.ipos, body.iquat = mass, center, [1.0, 0.0, 0.0, 0.0]
        body.fullinertia = [inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1],
                            inertia[0, 2], inertia[1, 2]]
        body.explicitinertial = True


def arm_spec(description: RobotDescription,
             base_position: Tuple[float, float, float] = (0.0, 0.0, 0.0)) -> mujoco.MjSpec:
    """Return a spec holding only the arm, its base frame at ``base_position`` (3,) m in world.

    Placed where the simulation places it (on its pedestal), the compiled hulls are the sim's
    to the last digit: distances do not depend on the placement, their round-off does.
    """
    spec = mujoco.MjSpec()
    spec.modelname = description.name
    spec.compiler.degree = False
    base = spec.worldbody.add_body(name=description.base_frame, pos=list(base_position))
    add_arm(spec, base, description, 1, 1)
    return spec
