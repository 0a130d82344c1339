"""The DMP generator's configuration and its demonstration (thesis §5.3, §6.3).

``GeneratorConfig`` holds every parameter of ``dmp_generator.generator.Generator`` with its
checks; ``load_demonstration`` builds or reads the demonstration it names (the ellipsoid arc of
Eq. 5.17, a minimum-jerk path of Eq. 5.16, a CSV file or an MCAP recording).
"""

from dataclasses import dataclass, fields
import math
from typing import Union

from dmp_generator.avoidance import CouplingParameters
from dmp_generator.demos import Demonstration, ellipsoid_arc, load_csv, load_mcap, \
    minimum_jerk, TABLE_5_2, TABLE_6_1, with_orientation
from dmp_generator.dmp import DmpParameters
from dmp_generator.learning import FITS
from hqp_controller.robot_description import DEFAULT_ROBOT, RobotDescription
import numpy as np

DEMOS = ('ellipsoid_arc', 'minimum_jerk', 'csv', 'mcap')
ARC_TABLES = {'5.2': TABLE_5_2, '6.1': TABLE_6_1}
# Largest factor by which Eq. 5.1 / 5.5 may scale the demonstrated shape along an axis.
MAX_SHAPE_GAIN = 100.0
#: Fewest demonstration samples per basis function learned from (see ``load_demonstration``).
MIN_SAMPLES_PER_BASIS = 2


@dataclass(frozen=True)
class GeneratorConfig:
    """Configuration of a ``Generator``; every field is a plain ROS parameter type.

    Attributes:
        demo: demonstration, one of ``DEMOS``.
        demo_path: CSV or MCAP file for ``csv`` / ``mcap``.
        demo_topic: PoseStamped or PointStamped topic for ``mcap``.
        arc_table: ``5.2`` or ``6.1``, parameters of the ellipsoid arc (Eq. 5.17).
        demo_start: (3,) start of the minimum-jerk demonstration (Eq. 5.16), m.
        demo_goal: (3,) goal of the minimum-jerk demonstration, m.
        demo_duration: duration of the synthetic demonstrations, s.
        demo_samples: sample count of the synthetic demonstrations.
        fit: ``trajectory`` or ``forcing`` (see ``dmp_generator.learning``).
        formulation: ``schaal`` | ``goal_separated`` | ``modified`` | ``prada`` (5.1/5.5/5.7/5.9).
        tau: timescale of the executed motions, s.
        n_basis: number of basis functions (Eq. 5.13).
        alpha_x: canonical system gain (Eq. 5.2).
        alpha_z: damping D = alpha_z; 0 takes Table 5.1's value for the formulation.
        beta_z: K = alpha_z beta_z; 0 takes alpha_z / 4.
        alpha_c: phase-stopping gain (Eq. 5.8), 1/m^2; 0 disables it.
        coupling: ``none`` | ``steering`` (Eq. 5.19) | ``dynamic_potential`` (Eq. 4.14).
        steering_gamma: gamma of Eq. 5.19.
        steering_beta: beta of Eq. 5.19, 1/rad.
        steering_decay: reach of the steering term, 1/m (factor exp(-k d)).
        potential_strength: lambda of Eq. 4.13.
        potential_beta: beta of Eq. 4.13.
        closed_loop: restart each step from the measured position (§6.3.3).
        goal_velocity_limit: speed at which the goal may move to a new goal mid-motion, m/s.
        goal_tolerance: distance to the goal under which a motion past tau is finished, m.
        substeps: integration sub-steps per call (for stiff coupling terms).
        max_dt: longest step integrated per call, s; longer gaps (a paused clock) are clamped.
        reach_clip: project targets beyond the UR10's reach onto its reach sphere (the node
            turns it on).
        reach_margin: how far inside the farthest reachable point the sphere is, m (a fully
            stretched arm is singular).
        robot: the arm whose reach is clipped to: a robot name or description (the UR10).
        orientation: also plan the tool orientation (a quaternion DMP on the shared phase),
            learned from the demonstration's orientations (csv with 8 columns, mcap
            PoseStamped) or, for the synthetic ones, a minimum-jerk rotation from
            ``demo_start_orientation`` to ``demo_goal_orientation``.
        demo_start_orientation: (4,) quaternion x, y, z, w of the synthetic demonstrations.
        demo_goal_orientation: (4,) their final orientation.
        goal_angular_velocity_limit: rate at which the goal orientation may move to a new one
            mid-motion, rad/s.
        goal_orientation_tolerance: angle to the goal orientation under which a motion past
            tau is finished, rad.
    """

    demo: str = 'ellipsoid_arc'
    demo_path: str = ''
    demo_topic: str = '/hqp/end_effector'
    arc_table: str = '6.1'
    demo_start: tuple = (0.0, 0.0, 0.0)
    demo_goal: tuple = (0.3, 0.3, 0.3)
    demo_duration: float = 10.0
    demo_samples: int = 1001
    fit: str = 'trajectory'
    formulation: str = 'modified'
    tau: float = 10.0
    n_basis: int = 100
    alpha_x: float = DmpParameters.alpha_x
    alpha_z: float = 0.0
    beta_z: float = 0.0
    alpha_c: float = 0.0
    coupling: str = 'none'
    steering_gamma: float = CouplingParameters.gamma
    steering_beta: float = CouplingParameters.beta
    steering_decay: float = CouplingParameters.distance_decay
    potential_strength: float = CouplingParameters.strength
    potential_beta: float = CouplingParameters.potential_beta
    closed_loop: bool = False
    goal_velocity_limit: float = 0.25
    goal_tolerance: float = 0.005
    substeps: int = 1
    max_dt: float = 0.1
    reach_clip: bool = False
    reach_margin: float = 0.05
    robot: Union[str, RobotDescription] = DEFAULT_ROBOT
    orientation: bool = False
    demo_start_orientation: tuple = (0.0, 0.0, 0.0, 1.0)
    demo_goal_orientation: tuple = (0.0, 0.0, 0.0, 1.0)
    goal_angular_velocity_limit: float = 1.0
    goal_orientation_tolerance: float = 0.005

    def __post_init__(self) -> None:
        if self.demo not in DEMOS:
            raise ValueError(f'demo must be one of {DEMOS}, got {self.demo!r}')
        if self.demo in ('csv', 'mcap') and not self.demo_path:
            raise ValueError(f'demo {self.demo!r} needs demo_path')
        if self.arc_table not in ARC_TABLES:
            raise ValueError(f'arc_table must be one of {sorted(ARC_TABLES)}, '
                             f'got {self.arc_table!r}')
        if self.fit not in FITS:
            raise ValueError(f'fit must be one of {FITS}, got {self.fit!r}')
        for name in ('demo_start', 'demo_goal'):
            value = tuple(float(v) for v in getattr(self, name))
            if len(value) != 3 or not all(math.isfinite(v) for v in value):
                raise ValueError(f'{name} must be 3 finite numbers, got {value}')
            object.__setattr__(self, name, value)
        for name in ('demo_start_orientation', 'demo_goal_orientation'):
            value = tuple(float(v) for v in getattr(self, name))
            if len(value) != 4 or not all(math.isfinite(v) for v in value) or \
                    math.hypot(*value) < 1e-9:
                raise ValueError(f'{name} must be a non-zero quaternion x, y, z, w, got {value}')
            object.__setattr__(self, name, value)
        for name in ('tau', 'demo_duration', 'goal_velocity_limit', 'goal_tolerance', 'max_dt',
                     'goal_angular_velocity_limit', 'goal_orientation_tolerance'):
            value = getattr(self, name)
            if not value > 0.0:
                raise ValueError(f'{name} must be > 0, got {value}')
        if not 0.0 <= self.reach_margin < 1.0:
            raise ValueError(f'reach_margin must be in [0, 1) m, got {self.reach_margin}')
        if int(self.substeps) != self.substeps or self.substeps < 1:
            raise ValueError(f'substeps must be an integer >= 1, got {self.substeps}')
        # Construct the parts once so that bad gains fail here, with their own messages.
        self.dmp_parameters()
        self.coupling_parameters()

    @classmethod
    def from_dict(cls, values: dict) -> 'GeneratorConfig':
        """Build from ROS parameters (or YAML), converting each value to its field's type.

        Args:
            values: field name -> value; missing fields keep their defaults.

        Returns:
            The configuration.

        Raises:
            ValueError: on an unknown name or a value of the wrong kind.
        """
        known = {field.name: field for field in fields(cls)}
        unknown = sorted(set(values) - set(known))
        if unknown:
            raise ValueError(f'unknown generator parameters: {unknown}')
        converted = {}
        for name, value in values.items():
            default = known[name].default
            try:
                if isinstance(default, bool):
                    if not isinstance(value, (bool, np.bool_)):
                        raise TypeError('expected a bool')
                    converted[name] = bool(value)
                elif isinstance(default, tuple):
                    converted[name] = tuple(float(v) for v in value)
                elif isinstance(default, (int, float, str)):
                    converted[name] = type(default)(value)
                else:
                    converted[name] = value
            except (TypeError, ValueError) as error:
                raise ValueError(f'parameter {name}: {value!r}: {error}') from None
        return cls(**converted)

    def dmp_parameters(self) -> DmpParameters:
        """Build the DMP's formulation and gains."""
        return DmpParameters(formulation=self.formulation, n_basis=self.n_basis,
                             alpha_x=self.alpha_x, alpha_z=self.alpha_z or None,
                             beta_z=self.beta_z or None, alpha_c=self.alpha_c)

    def coupling_parameters(self) -> CouplingParameters:
        """Build the coupling term's kind and gains."""
        return CouplingParameters(kind=self.coupling, gamma=self.steering_gamma,
                                  beta=self.steering_beta, distance_decay=self.steering_decay,
                                  strength=self.potential_strength,
                                  potential_beta=self.potential_beta)


def load_demonstration(config: GeneratorConfig) -> Demonstration:
    """Build or load the configured demonstration.

    Args:
        config: the generator configuration.

    Returns:
        The (P, 3) demonstration.

    Raises:
        ValueError: when the demonstration is not 3-D, cannot be read, or has fewer than
            ``MIN_SAMPLES_PER_BASIS`` samples per basis function.
    """
    if config.demo == 'ellipsoid_arc':
        demo = ellipsoid_arc(**ARC_TABLES[config.arc_table], duration=config.demo_duration,
                             n_samples=config.demo_samples)
    elif config.demo == 'minimum_jerk':
        demo = minimum_jerk(config.demo_start, config.demo_goal, config.demo_duration,
                            config.demo_samples)
    elif config.demo == 'csv':
        demo = load_csv(config.demo_path)
    else:
        demo = load_mcap(config.demo_path, config.demo_topic)
    if demo.n_dims != 3:
        raise ValueError(f'the generator needs a 3-D demonstration, got {demo.n_dims}-D')
    if config.orientation and demo.orientations is None:
        if config.demo in ('csv', 'mcap'):
            raise ValueError(f'orientation: the {config.demo} demonstration {config.demo_path} '
                             f'has no orientations (csv: t,x,y,z,qx,qy,qz,qw; mcap: PoseStamped)')
        demo = with_orientation(demo, config.demo_start_orientation,
                                config.demo_goal_orientation)
    samples = demo.times.size
    if samples < MIN_SAMPLES_PER_BASIS * config.n_basis:
        # Sparser, the fit's weights between the samples are free: 3 samples of a straight line
        # learned with 100 basis functions gave targets at 1e14 m/s.
        raise ValueError(f'the demonstration has {samples} samples, fewer than '
                         f'{MIN_SAMPLES_PER_BASIS} per basis function ({config.n_basis}): record '
                         f'or resample it denser, or lower n_basis')
    return demo
