"""``hqp-dmp experiments [NAME ...]``: rerun the thesis's experiments, check and tabulate them.

Every scenario of :data:`SCENARIOS` (``config/scenarios/<name>.yaml``) runs, one after the
other, through :func:`hqp_dmp.run.run`, the code path of ``hqp-dmp run`` (lockstep sim,
recorded to ``<runs>/<name>/<name>.mcap``). Its recording is measured with
:func:`hqp_dmp.run_metrics.compute_metrics` and :mod:`hqp_dmp.experiment_metrics`, checked against
the scenario's ``expect`` block and the acceptance rules below, then written to one Markdown
table (``bench/results/experiments.md``) with plots under ``docs/``. The exit code is 1 when any
check fails, so ``make experiments`` fails too.

``expect`` keys understood (all optional):

- ``contacts: 0``: no robot-obstacle contact in the sim's ground truth (the clearance must also
  stay > 0 whenever an obstacle exists).
- ``contacts_expected: true``: the thesis's set-up cannot avoid a contact (shown for the
  record): the sim must see one, and the clearance rule is waived.
- ``goal_error: e``: tool0 (sim ground truth) ends within ``e`` m of the last goal.
- ``stop_distance: [lo, hi]``: the goal is unreachable; tool0 ends between lo and hi m from it.
- ``final_clearance: [lo, hi]``: the arm ends between lo and hi m from the obstacles (it
  stopped at the surface rather than short of it).
- ``stuck: d``: tool0 ends farther than ``d`` m from the goal and moved < 1 cm in the last second.
- ``workspace_max`` / ``workspace_min`` (3 numbers, m), ``workspace_tolerance`` (m) and
  ``end_on_border`` (m): tool0 stays in the box and ends within that distance of its border.
- ``velocity_saturation: r``: some joint reaches r times its (possibly reduced) velocity limit.
"""

import argparse
from dataclasses import dataclass, field
import os
import sys
from typing import Any

from hqp_dmp import experiment_metrics as em
from hqp_dmp.recorded_run import load_run, Run
from hqp_dmp.run_metrics import ACCELERATION_LIMIT, compute_metrics, VELOCITY_LIMITS
from hqp_dmp.scenario import node_parameters, resolve, Scenario
import numpy as np

#: Commands must respect the velocity bounds (Eq. 3.6) up to round-off; the measured joint
#: speeds may exceed them by the servo's tracking error.
COMMAND_TOLERANCE = 1.0 + 1e-6
VELOCITY_TOLERANCE = 1.05
#: Time-to-goal tolerance, m ("reached within 1 cm").
GOAL_TOLERANCE = 0.01


@dataclass(frozen=True)
class Entry:
    """One experiment: scenario name, its number in the table, what the thesis did."""

    name: str
    number: str
    title: str
    safe_exits_allowed: bool = False


SCENARIOS = (
    Entry('workspace_limit', '1', '§3.2.3 workspace box (Eq. 3.9, Fig. 3.4)'),
    Entry('goal_on_obstacle', '2', '§6.1 attractor, sphere on the goal (Fig. 6.4)'),
    Entry('dmp_ellipsoid', '3', '§6.1 DMP arc of Table 6.1 (Fig. 6.5)'),
    Entry('safety_bounds', '4', '§6.2 reduced bounds (Fig. 6.6)'),
    Entry('avoid_in_stack', '5', '§6.3.1 avoidance in the stack (Fig. 6.7)'),
    Entry('avoid_in_dmp', '6', '§6.3.2 avoidance in the DMP, Eqs. 5.18 + 4.14 (Fig. 6.11)'),
    Entry('avoid_in_dmp_plain', '6p', '§6.3.2 as printed: plain stack, links unprotected'),
    Entry('avoid_vortex', '7', '§6.3.3 Table 4.4 adaptive stream (Fig. 6.13)'),
    Entry('avoid_vortex_table_4_4', '7p', '§6.3.3 with Table 4.4 as printed'),
    Entry('concave', '8a', '§3.2.6 concave obstacle, avoidance stack (Fig. 3.13)', True),
    Entry('concave_stream', '8b', '§4.5 concave obstacle, Table 4.4 stack (Fig. 4.27)', True),
    Entry('moving_obstacle', '9', 'beyond: sphere at 0.3 m/s, goal changed at 5 s', True),
)
BY_NAME = {entry.name: entry for entry in SCENARIOS}


@dataclass
class Outcome:
    """A scenario's run, its measurements and its failed checks."""

    entry: Entry
    scenario: Scenario
    summary: dict[str, Any]
    metrics: dict[str, Any]
    run: Run
    failures: list[str] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        """Whether every check of the scenario held."""
        return not self.failures


def _limits(scenario: Scenario) -> tuple[tuple[float, ...], float]:
    controller = node_parameters(scenario, 'controller')
    scale = float(controller.get('velocity_scale', 1.0))
    return (tuple(v * scale for v in VELOCITY_LIMITS),
            float(controller.get('acceleration_limit', ACCELERATION_LIMIT)))


def measure(entry: Entry, scenario: Scenario, summary: dict[str, Any], path: str) -> Outcome:
    """Measure a recorded run of ``scenario`` and check it; see the module docstring."""
    run = load_run(path)
    velocity_limits, accel_limit = _limits(scenario)
    metrics = compute_metrics(run, accel_limit=accel_limit, velocity_limits=velocity_limits)
    constraint, fields_on = em.avoidance_activations(run.status)
    goal = scenario.goals[-1].position if scenario.goals else None
    reached = None if goal is None else em.time_to_goal(run, goal, GOAL_TOLERANCE)
    metrics.update({
        'constraint_activations': constraint,
        'field_activations': fields_on,
        'time_to_goal_s': (None if reached is None
                           else max(reached - scenario.goals[0].t, 0.0)),
        'final_displacement_m': em.final_displacement(run),
        'sim_goal_error_m': summary.get('goal_error_m'),
        'safe_exits_total': summary.get('safe_exits'),
    })
    outcome = Outcome(entry, scenario, summary, metrics, run)
    outcome.failures = check(outcome)
    return outcome


def run_one(entry: Entry, runs_dir: str, duration: float | None = None) -> Outcome:
    """Run one scenario like ``hqp-dmp run`` does, record it under ``runs_dir`` and measure it."""
    from hqp_dmp.run import run

    scenario = Scenario.load(resolve(entry.name))
    out_dir = os.path.join(runs_dir, entry.name)
    summary = run(scenario, out_dir=out_dir, record=True, duration=duration)
    commands = np.array([c for _, c in summary.pop('commands', [])]).reshape(-1, 6)
    if len(commands):
        limits = np.asarray(_limits(scenario)[0])
        summary['max_command_ratio'] = (np.max(np.abs(commands), axis=0) / limits).tolist()
    path = summary.get('recording') or os.path.join(out_dir, f'{scenario.name}.mcap')
    return measure(entry, scenario, summary, path)


def _max(values: list[float] | None) -> float | None:
    return None if not values else float(max(values))


def check(outcome: Outcome) -> list[str]:
    """Return the failed acceptance checks of one scenario (empty when it passes)."""
    m, s, expect = outcome.metrics, outcome.summary, outcome.scenario.expect
    failures = []
    if s.get('stalled'):
        failures.append('the run stalled')
    has_obstacles = bool(outcome.scenario.obstacles)
    contacts = max(m.get('contact_samples') or 0, s.get('contact_steps') or 0)
    if 'contacts' in expect and contacts > int(expect['contacts']):
        failures.append(f'{contacts} samples with contacts')
    expected_contact = bool(expect.get('contacts_expected', False))
    if expected_contact and contacts == 0:
        failures.append('no contact, although this set-up cannot avoid one')
    clearance = m.get('min_clearance_m')
    if has_obstacles and not expected_contact and (clearance is None or not clearance > 0.0):
        failures.append(f'min clearance {clearance} m is not > 0')
    velocity = _max(m.get('max_velocity_ratio'))
    if velocity is None or velocity > VELOCITY_TOLERANCE:
        failures.append(f'measured max |qd|/limit {velocity} exceeds {VELOCITY_TOLERANCE}')
    command = _max(s.get('max_command_ratio'))
    if command is not None and command > COMMAND_TOLERANCE:
        failures.append(f'commanded max |qd|/limit {command} exceeds 1')
    if not outcome.entry.safe_exits_allowed and (s.get('safe_exits') or 0) > 0:
        failures.append(f'{s["safe_exits"]} safe exits')
    error = m.get('sim_goal_error_m')
    if 'goal_error' in expect and (error is None or error > float(expect['goal_error'])):
        failures.append(f'goal error {error} m > {expect["goal_error"]} m')
    if 'stop_distance' in expect:
        low, high = (float(v) for v in expect['stop_distance'])
        if error is None or not low <= error <= high:
            failures.append(f'stopped {error} m from the goal, not in [{low}, {high}] m')
    if 'final_clearance' in expect:
        low, high = (float(v) for v in expect['final_clearance'])
        final = float(outcome.run.clearance[-1]) if len(outcome.run.clearance) else None
        if final is None or not low <= final <= high:
            failures.append(f'final clearance {final} m, not in [{low}, {high}] m')
    if 'stuck' in expect:
        moved = m.get('final_displacement_m')
        if error is None or error <= float(expect['stuck']) or moved is None or moved > 0.01:
            failures.append(f'not stuck: {error} m from the goal, moved {moved} m in the last s')
    failures += _check_box(outcome.run, expect)
    if 'velocity_saturation' in expect and (
            velocity is None or velocity < float(expect['velocity_saturation'])):
        failures.append(f'velocity bounds never reached: max |qd|/limit {velocity}')
    return failures


def _check_box(run: Run, expect: dict[str, Any]) -> list[str]:
    if 'workspace_max' not in expect and 'workspace_min' not in expect:
        return []
    p_min = np.asarray(expect.get('workspace_min', [-np.inf] * 3), float)
    p_max = np.asarray(expect.get('workspace_max', [np.inf] * 3), float)
    failures = []
    excess = em.box_excess(run, p_min, p_max)
    tolerance = float(expect.get('workspace_tolerance', 0.0))
    if excess is None or excess > tolerance:
        failures.append(f'tool0 left the workspace box by {excess} m (> {tolerance} m)')
    if 'end_on_border' in expect and len(run.ee):
        border = em.box_border_distance(run.ee[-1], p_min, p_max)
        if border > float(expect['end_on_border']):
            failures.append(f'tool0 ends {border} m from the border of the box')
    return failures


@dataclass(frozen=True)
class Claim:
    """A comparison across scenarios that the acceptance asks for."""

    text: str
    holds: bool


def compare(outcomes: dict[str, Outcome]) -> list[Claim]:
    """Check the cross-scenario claims on the scenarios that ran (concave, §6.3.3 vs §6.3.1)."""
    claims = []
    stuck, stream = outcomes.get('concave'), outcomes.get('concave_stream')
    if stuck and stream:
        claims.append(Claim(
            'concave: stuck with the avoidance stack, escaped with the stream stack',
            stuck.passed and stream.passed))
    vortex, in_stack = outcomes.get('avoid_vortex'), outcomes.get('avoid_in_stack')
    if vortex and in_stack:
        claims.append(Claim('§6.3.3 has fewer rebounds (binding collision-avoidance episodes) '
                            'than §6.3.1', rebounds(vortex) < rebounds(in_stack)))
        jerk_vortex = vortex.metrics.get('jerk_rms_overall')
        jerk_stack = in_stack.metrics.get('jerk_rms_overall')
        claims.append(Claim('§6.3.3 has a lower jerk RMS than §6.3.1',
                            jerk_vortex is not None and jerk_stack is not None
                            and jerk_vortex < jerk_stack))
    return claims


def rebounds(outcome: Outcome) -> int:
    """Return the rebounds of §6.3.1: episodes in which the collision-avoidance rows bind.

    A field switching on (the stream of §6.3.3) is the intended avoidance, not a rebound; it is
    reported separately.
    """
    return outcome.metrics.get('constraint_activations') or 0


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='hqp-dmp experiments',
        description="Rerun the thesis's experiments (config/scenarios), check them against the "
        'acceptance rules, write the results table and the plots.')
    parser.add_argument('names', nargs='*', metavar='NAME',
                        help=f'scenarios to run (default all: {", ".join(BY_NAME)})')
    parser.add_argument('--runs', default=os.path.join('runs', 'experiments'), metavar='DIR',
                        help='where the recordings go (default runs/experiments)')
    parser.add_argument('--results', default=os.path.join('bench', 'results', 'experiments.md'),
                        metavar='FILE',
                        help='results table (default bench/results/experiments.md)')
    parser.add_argument('--docs', default='docs', metavar='DIR',
                        help='directory of the plots (default docs)')
    parser.add_argument('--no-write', action='store_true',
                        help='check only: write neither the table nor the plots')
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run ``hqp-dmp experiments`` with ``argv``; returns 0 when every check holds, else 1."""
    from hqp_dmp import experiment_report

    options = _parser().parse_args(sys.argv[1:] if argv is None else list(argv))
    unknown = [name for name in options.names if name not in BY_NAME]
    if unknown:
        print(f'hqp-dmp experiments: unknown scenarios {unknown}; known: {list(BY_NAME)}',
              file=sys.stderr)
        return 2
    entries = [BY_NAME[name] for name in options.names] or list(SCENARIOS)
    outcomes = {}
    for entry in entries:
        print(f'== {entry.number} {entry.name}: {entry.title}', flush=True)
        outcome = run_one(entry, options.runs)
        outcomes[entry.name] = outcome
        print(experiment_report.outcome_line(outcome), flush=True)
    claims = compare(outcomes)
    if not options.no_write:
        plots = experiment_report.write_plots(outcomes.values(), options.docs)
        experiment_report.write_results(list(outcomes.values()), claims, options.results,
                                        plots, len(entries) == len(SCENARIOS))
        print(f'wrote {options.results} and {sum(len(p) for p in plots.values())} plots '
              f'in {options.docs}')
    failed = [o for o in outcomes.values() if not o.passed] + [c for c in claims if not c.holds]
    for claim in claims:
        print(f'{"ok  " if claim.holds else "FAIL"} {claim.text}')
    for outcome in outcomes.values():
        for failure in outcome.failures:
            print(f'FAIL {outcome.entry.name}: {failure}')
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main())
