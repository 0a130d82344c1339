"""Per-tick CPU of the pinch escape on a frozen pincer scene, against the median tick.

The scene (default ``test/data/pincer_sweep_59_0338.yaml``, three ellipsoids converging on the
upper arm) runs in process as ``test/test_pinch_escape.py``'s frozen-scene test runs it: the
controller node's core on the node's and the scenario's parameters, ``UR10Sim`` in servo mode,
the true obstacles every tick, the goal or the scene's DMP from ``GOAL_TIME`` on. Every tick's
CPU (``time.thread_time``, the controller's ``tick_cpu_us``) is recorded, and the CPU of the
escape's own call (``PinchEscape.level``) is measured around it; a tick is a *decision* when
the escape made an evaluation in it, a *recheck* when it re-certified an escape under way,
else *plain*. Prints the median and p99 of each kind and their ratio to the median plain tick
of the same run, and how many ticks took more CPU than the control period (a missed deadline
on wall time, where the node holds the last command).

Usage::

    .venv/bin/python bench/escape_tick_cpu.py [--scene FILE] [--seconds 3.6] [--json OUT]
"""

import argparse
from dataclasses import fields, replace
import json
import os
import time

from dmp_generator.generator import Generator, GeneratorConfig
from hqp_controller.robot_description import load
from hqp_controller.targets import Goal, Target
from hqp_dmp.scenario import node_parameters, Scenario
from hqp_dmp.scene_model import GOAL_TIME
from hqp_dmp_ros.controller_params import make_controller, parameters
import numpy as np
from ur10_sim_bridge.sim import TIMESTEP, UR10Sim
import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENE = os.path.join(ROOT, 'test', 'data', 'pincer_sweep_59_0338.yaml')
DT = 0.01


def run(scene: str, seconds: float) -> dict:
    """Run the scene; return per-tick CPU (s) and escape CPU (s) by kind, and the outcome."""
    with open(scene, encoding='utf-8') as stream:
        data = yaml.safe_load(stream)
    scenario = Scenario.from_dict(data)
    description = load(scenario.robot)
    params = {p.name: p.default for p in parameters(description)}
    params.update(node_parameters(scenario, 'controller'))
    controller = make_controller(params, description)
    known = {f.name for f in fields(GeneratorConfig)}
    generator = Generator(replace(GeneratorConfig.from_dict(
        {k: v for k, v in node_parameters(scenario, 'dmp_generator').items() if k in known}),
        robot=description))
    escape = controller.escape
    level = escape.level
    spent = [0.0]

    def timed(*args, **kwargs):
        # The escape's share of the tick, measured where it runs.
        started = time.thread_time()
        try:
            return level(*args, **kwargs)
        finally:
            spent[0] = time.thread_time() - started

    escape.level = timed
    q0 = np.asarray(data['initial_q'], dtype=float)
    goal = np.asarray(scenario.goals[0].position, dtype=float)
    sim = UR10Sim(mode='servo', q0=q0)
    controller.reset(q0)
    ticks = {'plain': [], 'decision': [], 'recheck': []}
    shares = {'plain': [], 'decision': [], 'recheck': []}
    least, steps, goal_set = np.inf, 0, False
    for tick in range(int(round(seconds / DT))):
        now = tick * DT
        truth = scenario.obstacles_at(now)
        _, q, _ = sim.state()
        target = None
        if now >= GOAL_TIME - 1e-9 and data['mode'] == 'attractor':
            target = Goal(goal)
        elif now >= GOAL_TIME - 1e-9:
            tool = sim.tool0_pose()[0]
            if not goal_set:
                generator.set_goal(goal, tool)
                goal_set = True
            position, velocity, _ = generator.step(tool, now)
            target = Target(position, velocity)
        evaluations, checked = escape.evaluations, escape._checked
        output = controller.step(q, target, truth, now, goal=goal)
        if escape.evaluations != evaluations:
            kind = 'decision'
        elif escape._checked != checked:
            kind = 'recheck'
        else:
            kind = 'plain'
        ticks[kind].append(output.diagnostics['tick_cpu_us'] * 1e-6)
        shares[kind].append(spent[0])
        sim.set_command(output.command)
        sim.set_obstacles(truth)
        for _ in range(int(round(DT / TIMESTEP))):
            sim.step(TIMESTEP)
            least = min(least, sim.clearance())
            steps += int(sim.contacts() > 0)
    return {'ticks': ticks, 'escape': shares, 'least_clearance_m': float(least),
            'contact_steps': steps, 'escapes': escape.escapes}


def main() -> None:
    """Run the scene and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--scene', default=SCENE)
    parser.add_argument('--seconds', type=float, default=3.6)
    parser.add_argument('--json', help='file for the per-tick CPU times')
    options = parser.parse_args()
    result = run(options.scene, options.seconds)
    base = float(np.median(result['ticks']['plain']))
    print(f'least clearance {result["least_clearance_m"] * 100:.2f} cm, contact steps '
          f'{result["contact_steps"]}, escapes {result["escapes"]}')
    print('| ticks | count | tick CPU median ms | p99 ms | max ms | median / plain median | '
          'escape CPU median ms | p99 ms | over the period |')
    print('|---|---|---|---|---|---|---|---|---|')
    for kind in ('plain', 'decision', 'recheck'):
        values = np.asarray(result['ticks'][kind])
        shares = np.asarray(result['escape'][kind])
        if not len(values):
            print(f'| {kind} | 0 | | | | | | | |')
            continue
        print(f'| {kind} | {len(values)} | {np.median(values) * 1e3:.2f} | '
              f'{np.percentile(values, 99) * 1e3:.2f} | {values.max() * 1e3:.2f} | '
              f'{np.median(values) / base:.1f} | {np.median(shares) * 1e3:.2f} | '
              f'{np.percentile(shares, 99) * 1e3:.2f} | {int(np.sum(values > DT))} |')
    if options.json:
        with open(options.json, 'w', encoding='utf-8') as stream:
            json.dump(result, stream)


if __name__ == '__main__':
    main()
