"""Run sweep scenes in process with perfect perception: what the controller alone does.

Scene ``i`` of seed ``s`` is drawn as ``hqp-dmp sweep`` draws it (:mod:`hqp_dmp.scenes`), then
run without ROS: the controller node's core (``make_controller`` on the node's parameters and the
scenario's) and a ``UR10Sim`` in servo mode, 100 Hz, the scene's duration. The controller is
given the **true** obstacles with their true velocities every tick (no markers, no latency, no
tracker), so a contact here is the controller's, not perception's. Until the scene's goal time
the reference is None (hold still), then the goal (attractor) or the scene's DMP (tracking),
closed on tool0's measured position. Prints one line per scene: least ground-truth clearance,
obstacle-contact physics steps (2 ms; self and environment contacts not counted), the first
contact, the first tick whose hard avoidance level is infeasible (``slack_collision_avoidance``
> 1e-4) and the goal error at the end; and a summary line.

Usage::

    .venv/bin/python bench/contact_oracle.py --seed 29 --indices 254,315,25 [--stack NAME]
        [--task-parameters '{"collision_avoidance": {...}}'] [--json OUT]
"""

import argparse
from dataclasses import dataclass, fields, replace
import json
import sys
import time
from typing import Any, Callable

from contact_scenes import parse_indices
from dmp_generator.generator import Generator, GeneratorConfig
from hqp_controller.controller import Controller
from hqp_controller.robot_description import load
from hqp_controller.targets import Goal, Target
from hqp_dmp import scenes
from hqp_dmp.scenario import node_parameters, Scenario
from hqp_dmp.scene_model import GOAL_TIME
from hqp_dmp_ros.controller_params import make_controller, parameters
import numpy as np
from ur10_sim_bridge.sim import TIMESTEP, UR10Sim

DT = 0.01
#: Slack norm above which the hard avoidance level counts as infeasible.
INFEASIBLE = 1e-4
#: Diagnostic of the hard avoidance level's violation.
HARD_SLACK = 'slack_collision_avoidance'


@dataclass
class OracleResult:
    """One scene's outcome.

    Attributes:
        name: ``sweep_<seed>_<index>``.
        mode: tracking or attractor.
        avoidable: the scene's class.
        goal_free: the scene's class.
        min_clearance: least ground-truth clearance to the obstacles over every physics step, m.
        contact_steps: physics steps with an obstacle contact.
        first_contact: time of the first, s (None when none).
        infeasible_from: time of the first tick whose hard avoidance level is infeasible, s.
        goal_error: tool0's distance from the goal at the end, m.
        wall_time: s.
        escapes: pinch escapes taken (``hqp_controller.pinch_escape``; 0 without one).
    """

    name: str
    mode: str
    avoidable: bool
    goal_free: bool
    min_clearance: float
    contact_steps: int
    first_contact: float | None
    infeasible_from: float | None
    goal_error: float
    wall_time: float
    escapes: int = 0

    def line(self) -> str:
        """Return the outcome in a line."""
        first = '' if self.first_contact is None else f' first {self.first_contact:.2f} s'
        hard = ('' if self.infeasible_from is None
                else f' infeasible from {self.infeasible_from:.2f}')
        return (f'{self.name} {self.mode:9s} {"avoidable" if self.avoidable else "unavoid.":9s} '
                f'min {100 * self.min_clearance:6.1f} cm steps {self.contact_steps:5d}{first}'
                f'{hard} | goal error {100 * self.goal_error:.1f} cm | escapes {self.escapes} | '
                f'{self.wall_time:.0f} s')


def _generator(scenario: Scenario) -> Generator:
    """Return the DMP node's generator core for the scenario (its demo, tau, the config's rest).

    The node's own parameters (rate, timeouts, frame) are not the generator's and are left out.
    """
    known = {f.name for f in fields(GeneratorConfig)}
    params = {k: v for k, v in node_parameters(scenario, 'dmp_generator').items() if k in known}
    return Generator(replace(GeneratorConfig.from_dict(params), robot=load(scenario.robot)))


def controller_for(scenario: Scenario, stack: str = '',
                   task_parameters: dict[str, Any] | None = None) -> Controller:
    """Return the controller node's core for the scenario (another stack or tasks if given)."""
    description = load(scenario.robot)
    params = {p.name: p.default for p in parameters(description)}
    params.update(node_parameters(scenario, 'controller'))
    if stack:
        params['stack'] = stack
    controller = make_controller(params, description)
    if task_parameters:
        config = controller.config
        merged = {**config.task_parameters}
        for task, values in task_parameters.items():
            merged[task] = {**merged.get(task, {}), **values}
        controller = Controller(config, task_parameters=merged)
    return controller


def run_oracle(seed: int, index: int, stack: str = '',
               task_parameters: dict[str, Any] | None = None,
               duration: float = 12.0, settle: float = 0.0,
               observe: Callable[[float, Controller, Any, bool], bool] | None = None
               ) -> OracleResult:
    """Run scene ``index`` of ``seed`` with perfect perception (module docstring).

    The scene is drawn for ``duration`` s and run for ``duration + settle`` s (the sweep's
    ``settle_time``: 6 s after a 12 s scene). ``observe(now, controller, output, contact)``, if
    given, is called after every tick (``contact``: an obstacle contact in its physics steps);
    returning True ends the run there.
    """
    started = time.monotonic()
    workspace = _workspace()
    scene = scenes.generate_scene(seed, index, duration, '', workspace)
    classification = scenes.classify(scene, workspace)
    scenario = Scenario.from_dict(scene.to_scenario_dict())
    controller = controller_for(scenario, stack, task_parameters)
    q0 = np.asarray(scene.initial_q, dtype=float)
    goal = np.asarray(scene.goal, dtype=float)
    sim = UR10Sim(mode='servo', q0=q0)
    controller.reset(q0)
    generator = _generator(scenario) if scene.mode == 'tracking' else None
    substeps = int(round(DT / TIMESTEP))
    least, steps = np.inf, 0
    first_contact = infeasible_from = None
    goal_set = False
    for tick in range(int(round((duration + settle) / DT))):
        now = tick * DT
        truth = scenario.obstacles_at(now)
        _, q, _ = sim.state()
        tool = sim.tool0_pose()[0]
        target: Target | Goal | None = None
        if now >= GOAL_TIME - 1e-9:
            if generator is None:
                target = Goal(goal)
            else:
                if not goal_set:
                    generator.set_goal(goal, tool)
                    goal_set = True
                position, velocity, _ = generator.step(tool, now)
                target = Target(position, velocity)
        output = controller.step(q, target, truth, now, goal=goal)
        if infeasible_from is None and output.diagnostics.get(HARD_SLACK, 0.0) > INFEASIBLE:
            infeasible_from = now
        sim.set_command(output.command)
        sim.set_obstacles(truth)
        touched = False
        for k in range(substeps):
            sim.step(TIMESTEP)
            least = min(least, sim.clearance())
            if sim.contacts() > 0:
                steps += 1
                touched = True
                if first_contact is None:
                    first_contact = now + (k + 1) * TIMESTEP
        if observe is not None and observe(now, controller, output, touched):
            break
    error = float(np.linalg.norm(sim.tool0_pose()[0] - goal))
    escapes = 0 if controller.escape is None else controller.escape.escapes
    return OracleResult(scene.name, scene.mode, classification.avoidable,
                        classification.goal_free, float(least), steps, first_contact,
                        infeasible_from, error, time.monotonic() - started, escapes)


_workspaces: list = []


def _workspace() -> scenes.Workspace:
    """Return the collision geometry, made once per process."""
    if not _workspaces:
        _workspaces.append(scenes.Workspace())
    return _workspaces[0]


def summary(results: list[OracleResult]) -> str:
    """Return contacts, least clearance and goals reached (< 1 cm) of the avoidable scenes."""
    avoidable = [r for r in results if r.avoidable]
    touched = [r.name for r in avoidable if r.contact_steps > 0]
    free = [r for r in avoidable if r.goal_free]
    least = min((r.min_clearance for r in avoidable), default=float('nan'))
    return (f'{len(results)} scenes, {len(avoidable)} avoidable: {len(touched)} with obstacle '
            f'contacts ({sum(r.contact_steps for r in avoidable)} steps), least '
            f'{100 * least:.1f} cm; goal < 1 cm in {sum(r.goal_error < 0.01 for r in free)} of '
            f'{len(free)} free goals; touched: {touched}')


def main(argv: list[str] | None = None) -> int:
    """Run the scenes and print their lines; returns the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seed', type=int, required=True)
    parser.add_argument('--indices', required=True, help='e.g. 0-39,254')
    parser.add_argument('--duration', type=float, default=12.0)
    parser.add_argument('--settle', type=float, default=0.0,
                        help='s run after the scene (hqp-dmp sweep: 0.5 x duration)')
    parser.add_argument('--stack', default='')
    parser.add_argument('--task-parameters', default='',
                        help='JSON: task name -> parameters merged over the stack file')
    parser.add_argument('--json', default='', help='write every result here')
    options = parser.parse_args(argv)
    extra = json.loads(options.task_parameters) if options.task_parameters else None
    results = []
    for index in parse_indices(options.indices):
        result = run_oracle(options.seed, index, options.stack, extra, options.duration,
                            options.settle)
        results.append(result)
        print(result.line(), flush=True)
    print(summary(results), flush=True)
    if options.json:
        with open(options.json, 'w', encoding='utf-8') as stream:
            json.dump([vars(r) for r in results], stream, indent=1)
    return 0


if __name__ == '__main__':
    sys.exit(main())
