"""Pinch escapes: the candidates' profiles, the choice, and the controller holding one.

Real parts: the UR10 description through Pinocchio, the clearances of ``FreeSpace``, the HQP
controller of the default stack, and ``UR10Sim`` (MuJoCo) measuring the clearance.
"""

import copy
from dataclasses import fields, replace
import os

from diagnostic_msgs.msg import DiagnosticStatus
from dmp_generator.generator import Generator, GeneratorConfig
from hqp_controller.controller import Controller
from hqp_controller.free_space import FreeSpace
from hqp_controller.hqp import Level
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.pinch_escape import (best_candidate, Candidate, ESCAPING, PinchEscape,
                                         PinchEscapeConfig, profile)
from hqp_controller.robot_description import load
from hqp_controller.targets import Goal, Target
from hqp_dmp.scenario import node_parameters, Scenario
from hqp_dmp.scene_model import GOAL_TIME
from hqp_dmp.sweep import run_scene
from hqp_dmp_ros.controller_params import make_controller, parameters
from hqp_dmp_ros.controller_status import status_level
import numpy as np
import pytest
from ur10_sim_bridge.sim import TIMESTEP, UR10Sim
import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
STACK = os.path.join(ROOT, 'config', 'stacks', 'table_4_4_smooth.yaml')
SCENE = os.path.join(ROOT, 'test', 'data', 'pincer_sweep_47_0091.yaml')
#: Three moving ellipsoids converging on the upper arm; seed 59's campaign touched at 3.07 s.
SCENE_59_0338 = os.path.join(ROOT, 'test', 'data', 'pincer_sweep_59_0338.yaml')
#: Two moving spheres and a static one on the upper arm and the forearm, no pinch; seed 61's
#: campaign touched at 4.4 s.
SCENE_61_0086 = os.path.join(ROOT, 'test', 'data', 'infeasible_sweep_61_0086.yaml')
#: Six moving obstacles, the arm at rest where a certified escape ended, every candidate of the
#: 0.6 s hold touching; seed 71's campaign touched 1.2 s later (bench/results/c276_s10.md).
SCENE_71_0276 = os.path.join(ROOT, 'test', 'data', 'prolonged_sweep_71_0276.yaml')
Q0 = np.array([0.0, -1.2, 1.5, -1.87, -1.57, 0.0])
DT = 0.01
#: Two spheres closing on the upper arm from above and below at 0.4 m/s for 1.05 s, then
#: standing 8 cm either side of its capsule's middle.
SPEED, GAP, STOP = 0.4, 0.5, 1.05


def _stack(escape: bool, verified: bool = True, horizon: float | None = None) -> dict:
    """Return the default stack, without its escape or certificate, or with another horizon, s."""
    with open(STACK, encoding='utf-8') as stream:
        config = yaml.safe_load(stream)
    config = copy.deepcopy(config)
    if not escape:
        config.pop('pinch_escape')
    elif not verified:
        config['pinch_escape']['verified_after'] = ''
    if horizon is not None:
        for level in config['levels']:
            for task in level['tasks']:
                if 'horizon' in task:
                    task['horizon'] = horizon
    return config


def _pincer(middle: np.ndarray, t: float) -> list:
    """Return the two spheres at ``t`` s: moving until STOP, then at rest."""
    moving = t < STOP
    travel = SPEED * min(t, STOP)
    speed = SPEED if moving else 0.0
    return [Ellipsoid.sphere(middle + [0.0, 0.0, GAP - travel], 0.12, (0.0, 0.0, -speed),
                             'pincer/0'),
            Ellipsoid.sphere(middle + [0.0, 0.0, -GAP + travel], 0.12, (0.0, 0.0, speed),
                             'pincer/1')]


@pytest.fixture(scope='module')
def controller() -> Controller:
    return Controller({'stack': _stack(True)})


@pytest.fixture(scope='module')
def middle(controller: Controller) -> np.ndarray:
    kinematics = controller.robot.forward(Q0)
    return 0.5 * (kinematics.capsule_starts[0] + kinematics.capsule_ends[0])


def test_profile_ramps_holds_and_brakes_within_the_rate() -> None:
    qd0 = np.array([0.5, -1.0, 0.0])
    target = np.array([2.0, 1.0, 0.0])
    rate = np.array([5.0, 5.0, 5.0])
    times = np.arange(0.0, 1.6, 0.001)
    velocities, shift = profile(qd0, target, rate, 0.6, times)
    assert np.allclose(velocities[0], qd0)
    assert np.all(np.abs(np.diff(velocities, axis=0)) <= rate * 0.001 + 1e-9)
    assert np.allclose(velocities[times.searchsorted(0.55)], target)
    assert np.allclose(velocities[-1], 0.0)
    # The displacements are the velocities' integral.
    integral = np.concatenate(([np.zeros(3)], np.cumsum(
        0.5 * (velocities[1:] + velocities[:-1]) * 0.001, axis=0)))
    assert np.allclose(shift, integral, atol=1e-6)


def test_profile_cut_short_by_the_hold() -> None:
    velocities, _ = profile(np.zeros(1), np.array([3.0]), np.array([5.0]), 0.2,
                            np.array([0.2, 0.3, 0.4, 1.0]))
    assert velocities[:, 0] == pytest.approx([1.0, 0.5, 0.0, 0.0])


@pytest.mark.parametrize('mapping', [
    {'speed': 0.0}, {'ramp': 1.5}, {'hold': 0.0}, {'gain': -0.1}, {'joints': []},
    {'joints': [0, 0]}, {'joints': 'abc'}, {'after_level': ''}, {'hold': True}, {'bogus': 1},
    {'step': float('nan')}, {'long_hold': -0.5}])
def test_config_refuses_bad_values(mapping: dict) -> None:
    with pytest.raises(ValueError):
        PinchEscapeConfig.from_mapping(mapping)


def test_config_from_the_default_stack() -> None:
    config = PinchEscapeConfig.from_mapping(_stack(True)['pinch_escape'])
    assert config.joints == (0, 1, 2)
    assert config.watch == ('collision_avoidance', 'prediction')


def test_controller_refuses_an_unknown_level() -> None:
    stack = _stack(True)
    stack['pinch_escape'] = {'after_level': 'nowhere'}
    with pytest.raises(ValueError, match='after_level'):
        Controller({'stack': stack})


def test_best_candidate_is_the_greatest_least_clearance() -> None:
    candidates = [Candidate((0,), np.zeros(6), 0.01, 0.2, 0.6),
                  Candidate((1,), np.zeros(6), 0.05, 0.1, 0.6),
                  Candidate((-1,), np.zeros(6), 0.0501, 0.3, 0.6)]
    # Within a millimetre the mean decides.
    assert best_candidate(candidates).directions == (-1,)


def test_a_pincer_is_escaped_sideways_and_braking_is_not(controller: Controller,
                                                         middle: np.ndarray) -> None:
    escape = PinchEscape(controller.escape.config, controller.robot)
    obstacles = _pincer(middle, 0.0)
    candidates = {c.directions: c for c in escape.candidates(Q0, np.zeros(6), obstacles)}
    assert len(candidates) == 27
    brake = candidates[(0, 0, 0)]
    assert brake.clearance < 0.0  # at rest, the closing spheres reach the upper arm
    chosen = escape.decide(Q0, np.zeros(6), obstacles)
    assert chosen is not None and chosen.clearance >= brake.clearance + 0.02
    assert chosen.clearance > 0.0
    assert chosen is best_candidate(list(candidates.values())) or \
        chosen.clearance == candidates[chosen.directions].clearance


def test_no_escape_without_a_threat(controller: Controller) -> None:
    escape = PinchEscape(controller.escape.config, controller.robot)
    far = [Ellipsoid.sphere((-1.0, -1.0, 1.5), 0.1, (0.1, 0.0, 0.0))]
    assert escape.decide(Q0, np.zeros(6), far) is None
    # Nothing infeasible on the last tick: not even evaluated.
    assert escape.level(Q0, np.zeros(6), far, {'prediction': 0.0}, 0.0, DT) is None
    assert escape.evaluations == 1


def test_an_escape_is_held_until_it_stops(controller: Controller, middle: np.ndarray) -> None:
    escape = PinchEscape(controller.escape.config, controller.robot)
    slacks = {'prediction': 1.0}
    first = escape.level(Q0, np.zeros(6), _pincer(middle, 0.0), slacks, 0.0, DT)
    assert isinstance(first, Level) and escape.status == ESCAPING and escape.escapes == 1
    velocities = [first.lower.copy()]
    t = DT
    while escape.status == ESCAPING and t < 5.0:
        # Held whatever the slacks say: the obstacles are not looked at while it is.
        level = escape.level(Q0, velocities[-1], [], {}, t, DT)
        if level is not None:
            velocities.append(level.lower.copy())
        t += DT
    assert escape.status == '' and escape.escapes == 1 and escape.evaluations == 1
    velocities = np.array(velocities)
    assert np.all(np.abs(np.diff(velocities, axis=0)) <= controller.robot.qdd_max * DT + 1e-9)
    assert np.abs(velocities).max() > 1.0
    moving = np.flatnonzero(np.abs(velocities).max(axis=0) > 0.0)
    assert set(moving.tolist()) <= {0, 1, 2}


def _run(stack: dict, middle: np.ndarray, seconds: float = 2.5) -> tuple:
    """Hold the arm at Q0 (no target) in the pincer; least sim clearance, m, and escapes."""
    controller = Controller({'stack': stack})
    sim = UR10Sim(mode='servo', q0=Q0)
    controller.reset(Q0)
    least = np.inf
    for tick in range(int(round(seconds / DT))):
        t = tick * DT
        obstacles = _pincer(middle, t)
        _, q, _ = sim.state()
        output = controller.step(q, None, obstacles, t)
        sim.set_command(output.command)
        sim.set_obstacles(obstacles)
        for _ in range(int(round(DT / TIMESTEP))):
            sim.step(TIMESTEP)
            least = min(least, sim.clearance())
    escapes = 0 if controller.escape is None else controller.escape.escapes
    return least, escapes, output.diagnostics


def test_the_controller_leaves_the_pincer_with_more_room(middle: np.ndarray) -> None:
    # With the prediction level looking 1 s ahead the pincer is seen too late for it alone (the
    # case of an obstacle seen late or closing fast); the escape is what gets the arm out.
    without, none, _ = _run(_stack(False, horizon=1.0), middle)
    with_escape, escapes, diagnostics = _run(_stack(True, horizon=1.0), middle)
    assert none == 0 and escapes >= 1
    assert diagnostics['pinch_escapes'] == escapes
    assert with_escape > 0.0
    assert with_escape > without + 0.05


def test_the_default_stack_keeps_clear_of_the_pincer_with_or_without_the_escape(
        middle: np.ndarray) -> None:
    # Its 2.5 s horizon sees the pincer in time; the escape, when taken, keeps it clear too.
    without, _, _ = _run(_stack(False), middle)
    with_escape, _, _ = _run(_stack(True), middle)
    assert without > 0.0 and with_escape > 0.0


def _run_frozen_scene(stack: str, seconds: float = 3.0, scene: str = SCENE) -> tuple:
    """Run the frozen sweep scene as ``bench/contact_oracle.py`` does (perfect perception).

    The node's controller core on the node's and the scenario's parameters, ``UR10Sim`` in
    servo mode, the true obstacles with their true velocities every tick, the goal (attractor
    mode) or the scene's DMP (tracking) from GOAL_TIME on. Without the escape the arm touches
    at 1.5 s; with it the bench run (18 s, bench/results/sweep_contacts.md) stays clear
    throughout. Returns the least sim clearance, m, the physics steps with an obstacle
    contact and the escapes taken.
    """
    with open(scene, encoding='utf-8') as stream:
        data = yaml.safe_load(stream)
    scenario = Scenario.from_dict(data)
    description = load(scenario.robot)
    params = {p.name: p.default for p in parameters(description)}
    params.update(node_parameters(scenario, 'controller'))
    params['stack'] = stack
    controller = make_controller(params, description)
    known = {f.name for f in fields(GeneratorConfig)}
    generator_params = {k: v for k, v in node_parameters(scenario, 'dmp_generator').items()
                        if k in known}
    generator = Generator(replace(GeneratorConfig.from_dict(generator_params),
                                  robot=description))
    q0 = np.asarray(data['initial_q'], dtype=float)
    goal = np.asarray(scenario.goals[0].position, dtype=float)
    sim = UR10Sim(mode='servo', q0=q0)
    controller.reset(q0)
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
        output = controller.step(q, target, truth, now, goal=goal)
        sim.set_command(output.command)
        sim.set_obstacles(truth)
        for _ in range(int(round(DT / TIMESTEP))):
            sim.step(TIMESTEP)
            least = min(least, sim.clearance())
            steps += int(sim.contacts() > 0)
    escapes = 0 if controller.escape is None else controller.escape.escapes
    return least, steps, escapes


def test_a_frozen_sweep_pincer_touches_without_the_escape_and_stays_clear_with_it(tmp_path):
    plain = tmp_path / 'plain.yaml'
    plain.write_text(yaml.safe_dump(_stack(False)))
    least, steps, escapes = _run_frozen_scene(str(plain))
    assert steps > 0 and least < -0.02 and escapes == 0
    least, steps, escapes = _run_frozen_scene('table_4_4_smooth')
    assert escapes >= 1
    assert steps == 0 and least > 0.0


def test_the_status_says_the_escape() -> None:
    counters = {'other_command_publishers': 0, 'other_joint_state_publishers': 0}
    level, message = status_level(True, 'ok', 'goal', False,
                                  {'pinch_escape': ESCAPING, 'blocked_by': 'scenario/0'},
                                  counters, '/cmd')
    assert level == DiagnosticStatus.WARN and 'escaping a pinch' in message
    level, message = status_level(True, 'ok', 'goal', False, {'pinch_escape': ''}, counters,
                                  '/cmd')
    assert 'pinch' not in message


def test_the_run_summary_counts_the_escapes_of_the_frozen_pincer() -> None:
    """The node's diagnostics carry the escapes into the run summary (lockstep, markers)."""
    with open(SCENE, encoding='utf-8') as stream:
        scenario = yaml.safe_load(stream)
    scenario['duration'] = 3.0
    row = run_scene({'scenario': scenario, 'classification': {}, 'scene': {}})
    assert row['summary']['pinch_escapes'] >= 1


def _dense_least(escape: PinchEscape, q0: np.ndarray, target: np.ndarray, obstacles: list,
                 step: float = 0.002) -> float:
    """Return a candidate's least clearance sampled every ``step`` s (the certified bound)."""
    times = np.arange(0.0, escape._times[-1] + 1e-9, step)
    _, shift = profile(np.zeros(6), target, escape._rate, escape.config.hold, times)
    spaces = [escape._free.with_obstacles([
        Ellipsoid(o.center + o.velocity * float(t), o.semi_axes, o.rotation, name=o.name,
                  margin=o.margin) for o in obstacles]) for t in times]
    return min(space.clearance(q0 + s) for space, s in zip(spaces, shift))


def test_the_certificate_bounds_the_clearance_from_below(controller: Controller,
                                                         middle: np.ndarray) -> None:
    escape = PinchEscape(controller.escape.config, controller.robot)
    obstacles = _pincer(middle, 0.0)
    chosen = escape.decide(Q0, np.zeros(6), obstacles)
    assert chosen is not None
    certified = escape.certify(Q0, np.zeros(6), chosen.target, obstacles)
    assert 0.0 <= certified <= chosen.clearance + 1e-9
    assert certified <= _dense_least(escape, Q0, chosen.target, obstacles) + 1e-9
    # Braking to rest leaves the arm in the closing gap: not certified.
    assert escape.certify(Q0, np.zeros(6), np.zeros(6), obstacles) < 0.0
    # Far into the escape, from where the arm then is, the rest is still clear.
    assert escape.certify(Q0, np.zeros(6), chosen.target, obstacles, 0.5) >= certified - 1e-9


def test_a_certified_escape_outranks_the_hard_level(controller: Controller,
                                                    middle: np.ndarray) -> None:
    escape = PinchEscape(controller.escape.config, controller.robot)
    assert escape.config.verified_after == 'self_avoidance'
    level = escape.level(Q0, np.zeros(6), _pincer(middle, 0.0), {'prediction': 1.0}, 0.0, DT)
    assert level is not None and escape.verified
    names = [lv.name for lv in controller.stack.levels]
    assert controller._verified_at == names.index('self_avoidance') + 1
    assert controller._escape_at == names.index('collision_avoidance') + 1
    # Not configured: never verified, always below the hard level.
    plain = PinchEscape(replace(escape.config, verified_after=''), controller.robot)
    assert plain.level(Q0, np.zeros(6), _pincer(middle, 0.0), {'prediction': 1.0}, 0.0,
                       DT) is not None
    assert not plain.verified


def test_config_refuses_a_bad_verified_after() -> None:
    with pytest.raises(ValueError, match='verified_after'):
        PinchEscapeConfig.from_mapping({'verified_after': 3})
    with pytest.raises(ValueError, match='verify_step'):
        PinchEscapeConfig.from_mapping({'verify_step': 0.0})
    stack = _stack(True)
    stack['pinch_escape']['verified_after'] = 'nowhere'
    with pytest.raises(ValueError, match='nowhere'):
        Controller({'stack': stack})


def test_three_ellipsoids_on_the_upper_arm_stay_clear_with_a_certified_escape(tmp_path):
    """Frozen seed-59 scene 338: below the hard level the escape touched at 3.07 s."""
    below = tmp_path / 'below.yaml'
    below.write_text(yaml.safe_dump(_stack(True, verified=False)))
    least, steps, escapes = _run_frozen_scene(str(below), 3.6, SCENE_59_0338)
    assert escapes >= 1 and steps > 0 and least < 0.0
    least, steps, escapes = _run_frozen_scene('table_4_4_smooth', 3.6, SCENE_59_0338)
    assert escapes >= 1
    assert steps == 0 and least >= 0.0


def test_a_free_space_with_other_obstacles_measures_as_a_new_one(
        controller: Controller, middle: np.ndarray) -> None:
    """``FreeSpace.with_obstacles`` (the certificate's per-sample placements) changes nothing."""
    robot = controller.robot
    obstacles = _pincer(middle, 0.3) + [Ellipsoid((0.6, 0.2, 0.5), (0.3, 0.1, 0.15),
                                                  np.eye(3), name='still')]
    fresh = FreeSpace(robot, obstacles, obstacle_margin=0.02, horizon=0.0)
    moved = FreeSpace(robot, [], obstacle_margin=0.02, horizon=0.0).with_obstacles(obstacles)
    for q in (Q0, Q0 + 0.3, Q0 - 0.2):
        assert moved.clearances(q) == fresh.clearances(q)
        for a, b in zip(moved.capsule_clearances(q), fresh.capsule_clearances(q)):
            assert np.array_equal(a, b)
        assert moved.capsule_clearances(q)[0].min() == pytest.approx(fresh.clearances(q).obstacles)
    assert moved.capsule_rates.shape == (len(robot.segments) + 1, robot.dof)


def _clearance_to_surfaces(robot, obstacles: list, q: np.ndarray) -> float:
    """Return the capsules' least distance to the obstacles' surfaces at ``q``, m."""
    space = FreeSpace(robot, obstacles, obstacle_margin=0.0, environment_margin=0.0,
                      self_margin=0.0, horizon=0.0)
    return space.clearances(q).obstacles


def test_an_obstacle_leaving_its_estimate_gives_the_hard_level_its_rank_back(
        controller: Controller, middle: np.ndarray) -> None:
    """An obstacle deviates from its estimate under way (the class of seed 61's scene 205).

    A third sphere (r = 5 cm) stands beside the certified escape's path, estimated static at
    the decision; then it comes at the arm at 1 m/s (the tracker's ``max_obstacle_speed``; its
    first fitted velocity is taken as it is, so the estimate may jump from rest to it), seen
    exactly every tick. The arm, on the escape's profile, reaches it at 0.09 s, inside the
    0.2 s recheck: while the certified escape outranks the hard level, no observation may
    leave the envelope it was certified for, so the tick the sphere is more than
    ``deviation`` from its prediction the escape is certified again against it as now seen,
    fails (the sphere is then seen coming at the arm's path) and loses its rank, long before
    the contact.
    """
    robot = controller.robot
    escape = PinchEscape(controller.escape.config, robot)
    config = escape.config
    chosen = escape.decide(Q0, np.zeros(6), _pincer(middle, 0.0))
    assert chosen is not None
    hit, speed, radius = 0.15, 1.0, 0.05
    _, shift = profile(np.zeros(6), chosen.target, escape._rate, config.hold,
                       np.array([hit, hit + DT]))
    aim = robot.forward(Q0 + shift[0]).tool_position
    motion = robot.forward(Q0 + shift[1]).tool_position - aim
    side = -np.cross(motion, (0.0, 0.0, 1.0)) / np.linalg.norm(np.cross(motion, (0, 0, 1.0)))
    start = radius + speed * hit - 0.02

    def third(t: float) -> Ellipsoid:
        velocity = -speed * side if t > 0.0 else np.zeros(3)
        return Ellipsoid.sphere(aim + (start - speed * t) * side, radius, velocity, 'third')

    ranked, touching = [], []
    for tick in range(int(round(config.recheck / DT))):
        t = tick * DT
        velocity, shift = profile(np.zeros(6), chosen.target, escape._rate, config.hold,
                                  np.array([t]))
        observed = _pincer(middle, t) + [third(t)]
        assert escape.level(Q0 + shift[0], velocity[0], observed, {'prediction': 1.0}, t,
                            DT) is not None
        assert escape.status == ESCAPING
        ranked.append(escape.verified)
        touching.append(_clearance_to_surfaces(robot, observed, Q0 + shift[0]) < 0.0)
    # Certified at the decision (the sphere then static and clear), and the arm, if it went on,
    # reaches the sphere within the recheck interval.
    assert ranked[0] and any(touching)
    # Never ranked above the hard level on a tick the arm would touch the sphere as seen, nor
    # once the sphere has left its envelope.
    assert not any(r and c for r, c in zip(ranked, touching))
    left = next(tick for tick in range(len(ranked))
                if speed * tick * DT > config.deviation + 1e-12)
    assert not any(ranked[left:])


def test_an_escape_whose_certificate_fails_is_decided_afresh(
        controller: Controller, middle: np.ndarray) -> None:
    """A certified escape that fails its recheck is replaced at once (seed 71's scene 285).

    The escape is decided on the pincer alone; a tick later a third sphere (r = 5 cm) is seen,
    static, where the tool will be 0.5 s into that escape (an estimate that changes under way:
    in scene 285 the tracker's first velocity fits, bench/results/c285_s10.md). The rest of the
    escape is then certified against it and fails. Held below the hard level to the end of its
    profile, it was what the infeasible rows left of it for over a second; instead the
    candidates are evaluated afresh from the arm's state on that tick, and the escape taken is
    another one, certified clear of all three spheres.
    """
    robot = controller.robot
    escape = PinchEscape(controller.escape.config, robot)
    config = escape.config
    assert escape.level(Q0, np.zeros(6), _pincer(middle, 0.0), {'prediction': 1.0}, 0.0,
                        DT) is not None
    first = escape._chosen
    assert escape.verified and escape.escapes == 1
    _, shift = profile(np.zeros(6), first.target, escape._rate, config.hold,
                       np.array([0.5]))
    third = Ellipsoid.sphere(robot.forward(Q0 + shift[0]).tool_position, 0.05, (0.0, 0.0, 0.0),
                             'third')
    observed = _pincer(middle, DT) + [third]
    # The escape under way no longer passes against the spheres as now seen.
    assert escape.certify(Q0, np.zeros(6), first.target, observed, DT) < 0.0
    velocity, shift = profile(np.zeros(6), first.target, escape._rate, config.hold,
                              np.array([DT]))
    q, qd = Q0 + shift[0], velocity[0]
    assert escape.level(q, qd, observed, {'prediction': 1.0}, DT, DT) is not None
    assert escape.status == ESCAPING and escape.escapes == 2
    assert escape._chosen.directions != first.directions
    assert escape.verified
    assert escape.certify(q, qd, escape._chosen.target, observed) >= 0.0


def test_the_certificate_keeps_the_envelope_clear(controller: Controller,
                                                  middle: np.ndarray) -> None:
    """An obstacle anywhere within ``deviation`` of its prediction is covered by the bound."""
    escape = PinchEscape(controller.escape.config, controller.robot)
    obstacles = _pincer(middle, 0.0)
    chosen = escape.decide(Q0, np.zeros(6), obstacles)
    certified = escape.certify(Q0, np.zeros(6), chosen.target, obstacles)
    assert certified >= 0.0
    # Both spheres ``deviation`` ahead of their prediction all along (towards the arm): an
    # exact certificate of that motion holds too.
    plain = PinchEscape(replace(escape.config, deviation=0.0), controller.robot)
    ahead = [replace(o, center=o.center + np.sign(o.velocity) * escape.config.deviation)
             for o in obstacles]
    assert plain.certify(Q0, np.zeros(6), chosen.target, ahead) >= 0.0


def test_an_envelope_holds_only_the_certified_obstacles(controller: Controller,
                                                        middle: np.ndarray) -> None:
    escape = PinchEscape(controller.escape.config, controller.robot)
    deviation = escape.config.deviation
    assert escape.level(Q0, np.zeros(6), _pincer(middle, 0.0), {'prediction': 1.0}, 0.0,
                        DT) is not None and escape.verified
    assert escape.within(_pincer(middle, 0.05), 0.05)
    drifted = [replace(o, center=o.center + (0.0, 0.5 * deviation, 0.0))
               for o in _pincer(middle, 0.05)]
    assert escape.within(drifted, 0.05)
    assert not escape.within([replace(o, center=o.center + (0.0, 2 * deviation, 0.0))
                              for o in _pincer(middle, 0.05)], 0.05)
    # A margin grown by the tracker takes its share of the envelope.
    assert not escape.within([replace(o, margin=2 * deviation) for o in _pincer(middle, 0.05)],
                             0.05)
    stranger = Ellipsoid.sphere(middle + 2.0, 0.1, (0.0, 0.0, 0.0), 'stranger')
    assert not escape.within(_pincer(middle, 0.05) + [stranger], 0.05)
    assert escape.within(_pincer(middle, 0.05)[:1], 0.05)


#: A hard level's slack well above ``INFEASIBLE`` (m/s), as the controller reports it.
HARD_INFEASIBLE = {'collision_avoidance': 0.5}


def test_a_hard_level_infeasible_without_a_pinch_is_left_by_a_certified_escape(
        controller: Controller, middle: np.ndarray) -> None:
    """One sphere coming down on the upper arm: no pinch, the hard level infeasible.

    ``pinched`` needs two obstacles from opposite sides, so the escape used to leave this to
    the hard rows' least squares (seed 61's scenes 86 and 138:
    bench/results/infeasible_s9.md); now a candidate certified clear of it is taken and
    ranked above the hard level. With ``sustained_every`` 0 it is not.
    """
    lone = _pincer(middle, 0.0)[:1]
    escape = PinchEscape(controller.escape.config, controller.robot)
    assert escape.config.sustained_every > 0.0
    assert not escape.pinched(Q0, np.zeros(6), lone)
    assert escape.certify(Q0, np.zeros(6), np.zeros(6), lone) < 0.0
    level = escape.level(Q0, np.zeros(6), lone, HARD_INFEASIBLE, 0.0, DT)
    assert level is not None and escape.status == ESCAPING
    assert escape.verified and escape.sustained_escapes == 1
    assert escape.certify(Q0, np.zeros(6), escape._chosen.target, lone) >= 0.0
    off = PinchEscape(replace(escape.config, sustained_every=0.0), controller.robot)
    assert off.level(Q0, np.zeros(6), lone, HARD_INFEASIBLE, 0.0, DT) is None
    # Feasible hard rows (the prediction level alone infeasible) ask for no such search.
    quiet = PinchEscape(controller.escape.config, controller.robot)
    assert quiet.level(Q0, np.zeros(6), lone, {'prediction': 1.0}, 0.0, DT) is None
    assert quiet.sustained_evaluations == 0


def test_the_search_without_a_pinch_runs_once_every_sustained_every(
        controller: Controller, middle: np.ndarray) -> None:
    """Its CPU bound: a sphere too big and fast for any certificate, 1 s of hard infeasibility.

    Nothing is certified, so the hard level stays infeasible with no escape held, and the
    search (27 candidates and up to ``tries`` certificates, ~0.1 s of CPU:
    bench/results/infeasible_s9.md) runs on the first tick and then once every
    ``sustained_every`` s, not on every tick.
    """
    config = replace(controller.escape.config, sustained=0.0, sustained_every=0.2)
    escape = PinchEscape(config, controller.robot)
    searched = []
    for tick in range(int(round(1.0 / DT))):
        t = tick * DT
        wall = [Ellipsoid.sphere(middle + (0.0, 0.0, 0.9 - 1.0 * t), 0.8, (0.0, 0.0, -1.0),
                                 'wall')]
        before = escape.sustained_evaluations
        assert escape.level(Q0, np.zeros(6), wall, HARD_INFEASIBLE, t, DT) is None
        if escape.sustained_evaluations != before:
            searched.append(t)
    assert searched[0] == 0.0 and len(searched) == 5
    assert np.all(np.diff(searched) >= config.sustained_every - 1e-9)


def test_a_frozen_scene_held_by_three_obstacles_without_a_pinch_stays_clear(tmp_path):
    """Frozen seed-61 scene 86: main touched at 4.43 s (oracle), the hard level infeasible."""
    off = _stack(True)
    off['pinch_escape']['sustained_every'] = 0.0
    plain = tmp_path / 'off.yaml'
    plain.write_text(yaml.safe_dump(off))
    least, steps, _ = _run_frozen_scene(str(plain), 4.6, SCENE_61_0086)
    assert steps > 0 and least < 0.0
    least, steps, escapes = _run_frozen_scene('table_4_4_smooth', 4.6, SCENE_61_0086)
    assert escapes >= 1
    assert steps == 0 and least > 0.0


def test_obstacles_slower_to_pass_than_the_hold_are_left_by_a_long_hold(
        controller: Controller) -> None:
    """Frozen seed-71 scene 276: no certified escape of the 0.6 s hold, one of ``long_hold``.

    Every candidate that moves 0.6 s and then rests is in an obstacle's predicted way before
    its certificate ends; held 2 s, the shoulder pan's candidate is certified clear, and it is
    the escape taken (ranked above the hard level). With ``long_hold`` 0 none is certified.
    """
    with open(SCENE_71_0276, encoding='utf-8') as stream:
        data = yaml.safe_load(stream)
    obstacles = [replace(o, name=f'scenario/{i}')
                 for i, o in enumerate(Scenario.from_dict(data).obstacles_at(0.0))]
    q0, rest = np.asarray(data['initial_q'], dtype=float), np.zeros(6)
    escape = PinchEscape(controller.escape.config, controller.robot)
    assert escape.config.long_hold > escape.config.hold
    assert max(c.clearance for c in escape.candidates(q0, rest, obstacles)) < 0.0
    assert PinchEscape(escape.config, controller.robot).unpinched(q0, rest, obstacles) is None
    level = escape.level(q0, rest, obstacles, HARD_INFEASIBLE, 0.0, DT)
    assert level is not None and escape.verified and escape.prolonged_evaluations == 1
    assert escape._chosen.hold == escape.config.long_hold
    assert escape.certify(q0, rest, escape._chosen.target, obstacles, 0.0,
                          escape.config.long_hold) >= 0.0
    off = PinchEscape(replace(escape.config, long_hold=0.0), controller.robot)
    off.level(q0, rest, obstacles, HARD_INFEASIBLE, 0.0, DT)
    assert not off.verified and off.prolonged_evaluations == 0


def test_a_frozen_scene_whose_obstacles_outlast_the_hold_stays_clear(tmp_path):
    """Frozen seed-71 scene 276 in closed loop (perfect perception): main touched there."""
    least, steps, escapes = _run_frozen_scene('table_4_4_smooth', 2.5, SCENE_71_0276)
    assert escapes >= 1
    assert steps == 0 and least > 0.0
    off = _stack(True)
    off['pinch_escape']['long_hold'] = 0.0
    plain = tmp_path / 'off.yaml'
    plain.write_text(yaml.safe_dump(off))
    least, steps, _ = _run_frozen_scene(str(plain), 2.5, SCENE_71_0276)
    assert steps > 0 and least < 0.0
