"""MuJoCo model of an arm on a pedestal, built with MjSpec from its URDF (the UR10's by default).

The arm is a ``hqp_controller.robot_description.RobotDescription``, the one the controller
uses, turned into MuJoCo bodies by ``hqp_controller.arm_spec`` (the builder the controller's
``self_avoidance`` task compiles its collision hulls with too).

The world is: a floor at world z = 0, a thin column of height ``PEDESTAL_HEIGHT`` under
``base_link``, and a fixed pool of ``OBSTACLE_SLOTS`` mocap bodies with one ellipsoid geom each.
The floor and the column come from an ``hqp_controller.environment.Environment`` its caller
passes (the ROS layer loads the package's ``config/environment.yaml``; the source tree's when
None), the description the controller's ``environment_avoidance`` task reads too: one source of
truth.
The base frame (``base_link``) sits on top of the column, unrotated (world = base_link +
(0, 0, PEDESTAL_HEIGHT)), so every point with z < 0 in base_link (down to
``-PEDESTAL_HEIGHT``) outside the column is free space, as the thesis's points need.

Collision filtering (contype/conaffinity bits): robot geoms collide with the floor and the column
but not with each other (adjacent links' convex hulls overlap; the UR has no self-collision
model either); obstacle geoms collide with nothing, so they never push the robot.
Their contacts with the robot are a safety violation to report, measured with
``mj_geomDistance`` by ``ur10_sim_bridge.sim``, not a physical event.

``build_detector_model`` compiles the same world with other bits, for contact reports only (it
is never stepped with dynamics): there the robot's links touch the obstacles and each other,
except adjacent links (their hulls overlap at the joint) and the pairs of
``SELF_CONTACT_EXCLUDED``; the environment is left out of it, since the physics model's own
contacts already report it. MuJoCo collides the convex hulls of the meshes, so a self contact is
a conservative report.

Actuation: one torque motor per joint, its control range the URDF effort (N m). The velocity
servo that drives them (a model-based law, as on the UR's own controller) is in
``ur10_sim_bridge.sim``: MuJoCo's built-in velocity actuators are not used because the implicit
integration that keeps stiff velocity gains stable ignores torque saturation and then chatters.
"""

from dataclasses import dataclass
import itertools
from typing import Optional

from hqp_controller import arm_spec
from hqp_controller import environment as environment_shapes
from hqp_controller import robot_description
from hqp_controller.environment import Environment
from hqp_controller.robot_description import RobotDescription
import mujoco
import numpy as np

#: Height of base_link above the floor, m: base_link is at world (0, 0, PEDESTAL_HEIGHT). The
#: environment's floor must be PEDESTAL_HEIGHT below base_link (``environment_of`` checks it).
PEDESTAL_HEIGHT = 1.2
#: Physics timestep, s.
TIMESTEP = 0.002
#: Number of obstacle mocap slots compiled into the model.
OBSTACLE_SLOTS = 16
#: Where disabled obstacle slots are parked, m in world: far below the floor.
PARKED_POSITION = (0.0, 0.0, -100.0)

ROBOT_CONTYPE, ROBOT_CONAFFINITY = 1, 0
ENVIRONMENT_CONTYPE, ENVIRONMENT_CONAFFINITY = 0, 1
OBSTACLE_CONTYPE, OBSTACLE_CONAFFINITY = 0, 0
# The detector model's bits: robot-robot, robot-environment and robot-obstacle pairs only.
_DETECT_ROBOT, _DETECT_OBSTACLE = (1, 3), (2, 0)


def _description(description: Optional[RobotDescription]) -> RobotDescription:
    return description if description is not None else robot_description.load()


def environment_of(environment: Optional[Environment] = None) -> Environment:
    """Return ``environment``, or the source tree's ``config/environment.yaml`` when None.

    Raises:
        ValueError: its floor is not ``PEDESTAL_HEIGHT`` below base_link, where the world puts
            base_link.
    """
    environment = environment if environment is not None else environment_shapes.load()
    if environment.floor_height() != -PEDESTAL_HEIGHT:
        raise ValueError(f'the floor of the environment is at {environment.floor_height()} m '
                         f'in base_link; the simulated world needs it at {-PEDESTAL_HEIGHT} m')
    return environment


def urdf_text(resolve_packages: bool = False,
              description: Optional[RobotDescription] = None) -> str:
    """Return the arm's URDF (the UR10's by default), e.g. for ``/robot_description``.

    Args:
        resolve_packages: replace ``package://`` mesh URIs by ``file://`` absolute paths, for
            viewers that do not know the package.
        description: the arm; default the UR10.
    """
    return _description(description).urdf_text(resolve_packages)


def _add_shape(world: mujoco.MjsBody, shape: environment_shapes.Shape) -> None:
    """Add one environment shape (in base_link) as a world geom (in world coordinates)."""
    base = np.array([0.0, 0.0, PEDESTAL_HEIGHT])
    common = {'name': shape.name, 'contype': ENVIRONMENT_CONTYPE,
              'conaffinity': ENVIRONMENT_CONAFFINITY, 'rgba': [0.3, 0.3, 0.3, 1.0]}
    if isinstance(shape, environment_shapes.Cylinder):
        world.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                       size=[shape.radius, 0.5 * (shape.z_max - shape.z_min), 0.0],
                       pos=base + [*shape.center, 0.5 * (shape.z_min + shape.z_max)], **common)
    elif isinstance(shape, environment_shapes.Box):
        lower, upper = np.array(shape.lower), np.array(shape.upper)
        world.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=0.5 * (upper - lower),
                       pos=base + 0.5 * (lower + upper), **common)
    else:
        normal = np.array(shape.normal)
        quaternion = np.zeros(4)
        mujoco.mju_quatZ2Vec(quaternion, normal)
        common['rgba'] = [0.45, 0.5, 0.55, 1.0]
        world.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3.0, 3.0, 0.05],
                       pos=base + normal * shape.offset, quat=quaternion, **common)


def _add_environment(spec: mujoco.MjSpec, environment: Environment) -> None:
    """Add the environment shapes, lights and the obstacle slots to the world."""
    world = spec.worldbody
    world.add_light(name='sun', pos=[0.0, 0.0, 4.0], dir=[0.0, 0.0, -1.0])
    for shape in environment.shapes:
        _add_shape(world, shape)
    for slot in range(OBSTACLE_SLOTS):
        body = world.add_body(name=f'obstacle_{slot}', mocap=True, pos=PARKED_POSITION)
        body.add_geom(name=f'obstacle_{slot}', type=mujoco.mjtGeom.mjGEOM_ELLIPSOID,
                      size=[0.1, 0.1, 0.1], contype=OBSTACLE_CONTYPE,
                      conaffinity=OBSTACLE_CONAFFINITY, group=1, rgba=[0.9, 0.2, 0.2, 0.4],
                      density=0.0)


def build_spec(description: Optional[RobotDescription] = None,
               environment: Optional[Environment] = None) -> mujoco.MjSpec:
    """Build the MjSpec of the arm on its pedestal with floor, servos and obstacle slots.

    Args:
        description: the arm; default the UR10.
        environment: the static shapes (``environment_of``); default the source tree's.

    Returns:
        An uncompiled spec; ``build_spec().compile()`` gives the model.
    """
    description = _description(description)
    spec = mujoco.MjSpec()
    spec.modelname = f'{description.name}_on_pedestal'
    spec.option.timestep = TIMESTEP
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_EULER
    spec.compiler.degree = False
    _add_environment(spec, environment_of(environment))
    base = spec.worldbody.add_body(name=description.base_frame, pos=[0.0, 0.0, PEDESTAL_HEIGHT])

    arm_spec.add_arm(spec, base, description, ROBOT_CONTYPE, ROBOT_CONAFFINITY)
    return spec


def build_model(description: Optional[RobotDescription] = None,
                environment: Optional[Environment] = None) -> mujoco.MjModel:
    """Compile the model of ``build_spec(description, environment)``.

    Returns:
        The compiled model: joints, actuators, qpos and qvel in the description's joint order.
    """
    description = _description(description)
    model = build_spec(description, environment).compile()
    names = tuple(model.joint(index).name for index in range(model.njnt))
    if names != description.joint_names:
        raise ValueError(f'unexpected joint order {names}')
    return model


def build_detector_model(description: Optional[RobotDescription] = None,
                         environment: Optional[Environment] = None) -> mujoco.MjModel:
    """Compile the world for contact reports: the robot's obstacle and self contacts.

    The same bodies, geoms and joint order as ``build_model``; robot geoms collide with each
    other (adjacent bodies are filtered by MuJoCo, the description's ``self_contact_excluded``
    explicitly) and with the obstacles, the environment with nothing. MuJoCo never collides two
    bodies welded to the world, so the base and the mocap obstacles get explicit pairs. Only
    ``mj_kinematics`` and ``mj_collision`` are meant to run on it.

    Args:
        description: the arm; default the UR10.
        environment: the static shapes (``environment_of``); default the source tree's.
    """
    description = _description(description)
    spec = build_spec(description, environment)
    base_geoms = []
    for geom in spec.geoms:
        if geom.name.startswith('obstacle_'):
            geom.contype, geom.conaffinity = _DETECT_OBSTACLE
        elif geom.contype == ROBOT_CONTYPE:
            geom.contype, geom.conaffinity = _DETECT_ROBOT
            if geom.parent.name == description.base_frame:
                base_geoms.append(geom.name)
        elif geom.conaffinity == ENVIRONMENT_CONAFFINITY:
            geom.contype, geom.conaffinity = 0, 0
    for first, second in description.self_contact_excluded:
        spec.add_exclude(bodyname1=first, bodyname2=second)
    for name, slot in itertools.product(base_geoms, range(OBSTACLE_SLOTS)):
        spec.add_pair(geomname1=name, geomname2=f'obstacle_{slot}')
    return spec.compile()


@dataclass(frozen=True)
class ModelIndex:
    """Ids of the parts of the compiled model that the simulation addresses.

    Attributes:
        robot_geoms: (n,) ids of the robot's collision geoms (base included).
        obstacle_geoms: (OBSTACLE_SLOTS,) ids of the obstacle geoms, by slot.
        obstacle_mocap: (OBSTACLE_SLOTS,) mocap ids of the obstacle bodies, by slot.
        tool0_site: id of the tool frame's site (``tool0`` on the URs).
        base_site: id of the base frame's site (its frame is the base frame).
        q_min: (n,) lower joint limits, rad.
        q_max: (n,) upper joint limits, rad.
        effort: (n,) torque limits, N m.
        qd_max: (n,) URDF velocity limits, rad/s.
    """

    robot_geoms: np.ndarray
    obstacle_geoms: np.ndarray
    obstacle_mocap: np.ndarray
    tool0_site: int
    base_site: int
    q_min: np.ndarray
    q_max: np.ndarray
    effort: np.ndarray
    qd_max: np.ndarray

    @classmethod
    def of(cls, model: mujoco.MjModel,
           description: Optional[RobotDescription] = None) -> 'ModelIndex':
        """Look the ids up in a model compiled by ``build_model`` (of ``description``)."""
        description = _description(description)
        robot_bodies = {model.body(name).id for name in (description.base_frame,) + tuple(
            model.body(model.jnt_bodyid[j]).name for j in range(model.njnt))}
        robot_geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] in robot_bodies]
        obstacle_geoms = [model.geom(f'obstacle_{slot}').id for slot in range(OBSTACLE_SLOTS)]
        obstacle_mocap = [model.body_mocapid[model.body(f'obstacle_{slot}').id]
                          for slot in range(OBSTACLE_SLOTS)]
        joints = {joint.name: joint for joint in arm_spec.parse_joints(description.urdf_text())}
        return cls(robot_geoms=np.array(robot_geoms), obstacle_geoms=np.array(obstacle_geoms),
                   obstacle_mocap=np.array(obstacle_mocap),
                   tool0_site=model.site(description.tool_frame).id,
                   base_site=model.site(description.base_frame).id,
                   q_min=model.jnt_range[:, 0].copy(), q_max=model.jnt_range[:, 1].copy(),
                   effort=np.array([joints[name].effort for name in description.joint_names]),
                   qd_max=np.array([joints[name].velocity
                                    for name in description.joint_names]))
