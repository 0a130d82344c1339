"""The tasks of the stack, one module per family: its builder class and its rows together.

``base`` holds what every family shares (``Rows``, ``Task``, ``TickState``, the braking bound of
the avoidance rows); each family module defines one or more ``Task`` subclasses and the maths
of their rows. ``TASK_TYPES`` is the registry the stack builds its levels from: a new family
is a new module here, one import below and one entry in ``TASK_TYPES``; its shared avoidance
helpers (``Braking``, ``avoidance_lower``, ``capsule_margins``) come from
``collision_avoidance``.
"""

from hqp_controller.tasks.collision_avoidance import CollisionAvoidanceTask
from hqp_controller.tasks.environment_avoidance import EnvironmentAvoidanceTask
from hqp_controller.tasks.field import FieldTask
from hqp_controller.tasks.joint_bounds import SafetyBoundsTask
from hqp_controller.tasks.orientation import OrientationConeTask, OrientationTask, PoseTask
from hqp_controller.tasks.posture import PostureTask
from hqp_controller.tasks.reference import ReferenceTask
from hqp_controller.tasks.self_avoidance import SelfAvoidanceTask
from hqp_controller.tasks.workspace import WorkspaceTask

#: Every task type by its ``type`` name in a stack's YAML.
TASK_TYPES = {cls.type_name: cls for cls in (
    SafetyBoundsTask, WorkspaceTask, CollisionAvoidanceTask, EnvironmentAvoidanceTask,
    SelfAvoidanceTask, ReferenceTask, PostureTask, FieldTask, OrientationTask, PoseTask,
    OrientationConeTask)}
