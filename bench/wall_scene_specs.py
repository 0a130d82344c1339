"""The scenes of ``bench/wall_scenes.py``: head-on spheres, static ones with jitter, sweep ones.

Each scene says where the arm starts, what it is told and how its obstacles truly move; the
runner of ``wall_scenes.py`` feeds them to the three processes on wall time.
"""

from dataclasses import dataclass
import math

from hqp_controller.obstacles import Ellipsoid
from hqp_dmp import scenes, sweep
import numpy as np
from ur10_sim_bridge.sim import UR10Sim

Q0 = (0.6106, -0.1697, 1.4811, -2.0587, -1.5797, 0.0)
HEAD_ON = {'x': (1.0, 0.0, 0.0), 'y': (0.0, 1.0, 0.0), 'z': (0.0, 0.0, -1.0),
           'xy': (1.0, 1.0, 0.0)}
HEAD_ON_SPEED, HEAD_ON_RADIUS, HEAD_ON_DISTANCE, HEAD_ON_VANISH = 0.3, 0.1, 0.6, 3.0
STATIC_SIDES = {'below': (0.0, 0.0, -1.0), 'beside': (1.0, -1.0, 0.0)}
STATIC_RADIUS, STATIC_CLEARANCE = 0.1, 0.05
#: s of wall time each kind of scene is drawn for (sweep scenes then settle as the sweep's do).
SECONDS = {'head_on': 5.0, 'static_jitter': 6.0, 'sweep': 12.0}
#: s: the motion of a static-jitter scene is measured from here on (start-up transients out).
STILL_FROM = 1.0


@dataclass
class WallScene:
    """One scene: where the arm starts, what it is told, and the obstacles' true motion.

    Attributes:
        name: row name.
        kind: ``head_on``, ``static_jitter`` or ``sweep``.
        scenario: the scenario data (``Scenario.from_dict``) the nodes' parameters come from.
        goal: (3,) m, base_link.
        obstacles: the true obstacles (``scenes.SceneObstacle``, moving from t = 0).
        vanish: s after which the obstacles are removed (inf: never).
        label: the scene's class (``scenes.classify``'s label for sweep scenes).
        seconds: s of wall time it runs after its start.
    """

    name: str
    kind: str
    scenario: dict
    goal: np.ndarray
    obstacles: list
    vanish: float = math.inf
    label: str = 'avoidable, goal free'
    seconds: float = 0.0


def _still_scenario(name: str, seconds: float) -> dict:
    return {'name': name, 'duration': seconds, 'initial_q': list(Q0), 'mode': 'attractor',
            'sim': {'mode': 'servo'}}


def _sphere(center: np.ndarray, radius: float, velocity: np.ndarray | None = None
            ) -> scenes.SceneObstacle:
    return scenes.SceneObstacle(center=tuple(float(v) for v in center),
                                semi_axes=(radius,) * 3,
                                velocity=tuple(float(v) for v in (
                                    np.zeros(3) if velocity is None else velocity)))


def _at_clearance(sim: UR10Sim, tool: np.ndarray, direction: np.ndarray, radius: float,
                  clearance: float) -> np.ndarray:
    """Return the centre (3,) m on ``direction`` from the tool at that mesh clearance."""
    unit = direction / np.linalg.norm(direction)
    low, high = radius, radius + 1.0
    for _ in range(40):
        middle = 0.5 * (low + high)
        sim.set_obstacles([Ellipsoid.sphere(tool + unit * middle, radius)])
        low, high = (middle, high) if sim.clearance() < clearance else (low, middle)
    sim.set_obstacles([])
    return tool + unit * high


def make_scenes(count: int, seed: int) -> list[WallScene]:
    """Return ``count`` scenes: the four head-on, the two static-jitter, then sweep scenes."""
    sim = UR10Sim(mode='servo', q0=list(Q0))
    tool = np.asarray(sim.tool0_pose()[0], dtype=float)
    chosen: list[WallScene] = []
    for axis, direction in HEAD_ON.items():
        unit = np.asarray(direction) / np.linalg.norm(direction)
        center = tool + unit * (HEAD_ON_DISTANCE + HEAD_ON_RADIUS)
        chosen.append(WallScene(
            f'head_on_{axis}', 'head_on', _still_scenario(f'head_on_{axis}', SECONDS['head_on']),
            tool, [_sphere(center, HEAD_ON_RADIUS, -HEAD_ON_SPEED * unit)], HEAD_ON_VANISH,
            seconds=SECONDS['head_on']))
    for side, direction in STATIC_SIDES.items():
        center = _at_clearance(sim, tool, np.asarray(direction), STATIC_RADIUS, STATIC_CLEARANCE)
        chosen.append(WallScene(
            f'static_jitter_{side}', 'static_jitter',
            _still_scenario(f'static_jitter_{side}', SECONDS['static_jitter']), tool,
            [_sphere(center, STATIC_RADIUS)], seconds=SECONDS['static_jitter']))
    sim.close()
    workspace = scenes.Workspace()
    index = 0
    while len(chosen) < count:
        scene = scenes.generate_scene(seed, index, SECONDS['sweep'], '', workspace)
        index += 1
        classification = scenes.classify(scene, workspace)
        if not classification.avoidable:
            continue
        # Run on as `hqp-dmp sweep` runs its scenes, so that a detour has time to finish.
        seconds = scene.duration + sweep.settle_time(scene.duration, None)
        scenario = {**scene.to_scenario_dict(), 'duration': seconds}
        chosen.append(WallScene(scene.name, 'sweep', scenario, np.array(scene.goal),
                                list(scene.obstacles), label=classification.label,
                                seconds=seconds))
    return chosen[:count]
