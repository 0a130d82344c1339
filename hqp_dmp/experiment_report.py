"""The experiments' results table (Markdown) and plots, from measured outcomes.

Plots per scenario under ``docs/``: ``<name>_joint_velocities.png``, ``<name>_clearance.png``
and ``<name>_tracking_error.png`` (from :func:`hqp_dmp.run_plots.make_plots`) and
``<name>_path.png``: tool0's path in 3-D with the DMP's targets, the DMP's path without
obstacles (Fig. 6.14's green curve; for an attractor the straight line to the goal), the goals
and the obstacles.
"""

import datetime
import os
import shutil
import tempfile
from typing import Any, Iterable

from hqp_dmp import experiment_metrics as em
from hqp_dmp.run_metadata import git_commit
from hqp_dmp.run_metrics import VELOCITY_LIMITS
from hqp_dmp.run_plots import make_plots
from hqp_dmp.scenario import node_parameters
import numpy as np

COMMAND = 'make experiments  # = .venv/bin/hqp-dmp experiments'


def _fmt(value: Any, scale: float = 1.0, digits: int = 1) -> str:
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return '—'
    return f'{value * scale:.{digits}f}'


def _max(values: list[float] | None) -> float | None:
    return None if not values else float(max(values))


def _rebounds(metrics: dict[str, Any]) -> str:
    constraint, fields_on = metrics.get('constraint_activations'), metrics.get('field_activations')
    if constraint is None and fields_on is None:
        return '— (none in stack)'
    return f'{_fmt(constraint, digits=0)} / {_fmt(fields_on, digits=0)}'


def _clearance(outcome: Any) -> str:
    if not outcome.scenario.obstacles:
        return '— (none)'
    return _fmt(outcome.metrics.get('min_clearance_m'), 100.0)


def table_row(outcome: Any) -> str:
    """Return the Markdown table row of one outcome."""
    m, s = outcome.metrics, outcome.summary
    tracking = m.get('tracking_rms_m') if _mode(outcome) == 'tracking' else None
    contacts = max(m.get('contact_samples') or 0, s.get('contact_steps') or 0)
    cells = [
        outcome.entry.number, f'`{outcome.entry.name}` {outcome.entry.title}',
        str(contacts), _clearance(outcome), _fmt(m.get('sim_goal_error_m'), 1000.0),
        _fmt(m.get('time_to_goal_s'), digits=2), _fmt(tracking, 1000.0),
        _fmt(_max(m.get('max_velocity_ratio')), digits=2),
        _fmt(_max(m.get('max_acceleration_ratio')), digits=2),
        _fmt(m.get('jerk_rms_overall'), digits=1), _rebounds(m), str(s.get('safe_exits', '—')),
        _fmt(m.get('solve_time_us_p50'), digits=0) + ' / '
        + _fmt(m.get('solve_time_us_p99'), digits=0),
        _verdict(outcome),
    ]
    return '| ' + ' | '.join(cells) + ' |'


def _verdict(outcome: Any) -> str:
    if not outcome.passed:
        return 'FAIL: ' + '; '.join(outcome.failures)
    if outcome.scenario.expect.get('contacts_expected'):
        return 'pass (the contact this set-up cannot avoid)'
    return 'pass'


HEADER = (
    '| # | scenario | contacts | min clearance [cm] | goal error at end [mm] | '
    'time to goal [s] | tracking RMS [mm] | max \\|q̇\\|/limit | max \\|q̈\\|/limit | '
    'jerk RMS [rad/s³] | rebounds (constraint / field) | safe exits | solver p50 / p99 [µs] | '
    'acceptance |\n'
    '|---|---|---|---|---|---|---|---|---|---|---|---|---|---|'
)


def _mode(outcome: Any) -> str:
    return str(node_parameters(outcome.scenario, 'controller').get('mode', 'tracking'))


def comparison_text(outcomes: dict[str, Any]) -> str:
    """Describe §6.3's three approaches (scenarios 5-7) with their numbers."""
    names = ('avoid_in_stack', 'avoid_in_dmp', 'avoid_vortex')
    if not all(name in outcomes for name in names):
        return 'Run scenarios 5-7 together for the comparison of §6.3.'
    stack, dmp, vortex = (outcomes[name].metrics for name in names)

    def numbers(m: dict[str, Any]) -> str:
        return (f'jerk RMS {_fmt(m.get("jerk_rms_overall"))} rad/s³, max |q̈|/limit '
                f'{_fmt(_max(m.get("max_acceleration_ratio")), digits=2)}, min clearance '
                f'{_fmt(m.get("min_clearance_m"), 100.0)} cm, tracking RMS '
                f'{_fmt(m.get("tracking_rms_m"), 1000.0)} mm, goal error '
                f'{_fmt(m.get("sim_goal_error_m"), 1000.0)} mm')

    order = sorted(names, key=lambda n: outcomes[n].metrics.get('jerk_rms_overall') or np.inf)
    return '\n'.join([
        'Same arc (Table 6.1, DMP Eq. 5.7 closed on the measured end-effector), same sphere '
        '(centre (0.0, 1.0, -0.1) m, R = 0.3 m), same start, three places for the avoidance:',
        '',
        f'- **§6.3.1, avoidance in the stack** (Eqs. 3.11-3.12 as inequalities above tracking): '
        f'the collision-avoidance rows bound in '
        f'{_fmt(stack.get("constraint_activations"), digits=0)} episode(s) (the thesis saw '
        'several, "rebounds": the DMP, restarted from the deviated end-effector, aims into the '
        f'sphere again). {numbers(stack)}.',
        f'- **§6.3.2, avoidance in the DMP** (Eq. 5.18 with the potential of Eq. 4.14): the '
        f'target itself bends around the sphere; the stack has no row for tool0, only the '
        f'link segments of Eq. 3.12 (see 6p below), which bound in '
        f'{_fmt(dmp.get("constraint_activations"), digits=0)} episode(s). {numbers(dmp)}.',
        f'- **§6.3.3, adaptive stream in the stack** (Table 4.4): the stream switched on '
        f'{_fmt(vortex.get("field_activations"), digits=0)} time(s) and the hard constraint '
        f'bound {_fmt(vortex.get("constraint_activations"), digits=0)} time(s). '
        f'{numbers(vortex)}.',
        '',
        'Smoothest to roughest by jerk RMS: ' + ' < '.join(f'`{n}`' for n in order) + '.',
    ] + _as_printed(outcomes))


def _as_printed(outcomes: dict[str, Any]) -> list[str]:
    lines = []
    plain = outcomes.get('avoid_in_dmp_plain')
    if plain is not None:
        lines += ['', f'As printed, §6.3.2 has a plain stack (6p): tool0 clears the sphere by '
                  f'{_fmt(_tool_clearance(plain), 100.0)} cm but nothing protects the links and '
                  f'the forearm goes through it (min clearance '
                  f'{_fmt(plain.metrics.get("min_clearance_m"), 100.0)} cm, '
                  f'{plain.metrics.get("contact_samples")} contact samples); scenario 6 therefore '
                  'keeps the link-segment rows of Eq. 3.12 in the stack.']
    printed = outcomes.get('avoid_vortex_table_4_4')
    if printed is not None:
        m = printed.metrics
        lines += ['', f'As printed, Table 4.4 (7p) gives its stream the tracked target as goal: '
                  f'the target is a point just ahead of tool0, so the angle test of Fig. 4.18 '
                  'hardly passes: the stream switched on '
                  f'{_fmt(m.get("field_activations"), digits=0)} times; the avoidance is the '
                  'collision constraint of §6.3.1 (jerk RMS '
                  f'{_fmt(m.get("jerk_rms_overall"))} rad/s³, rebounds '
                  f'{_fmt(m.get("constraint_activations"), digits=0)}). Scenario 7 steers the '
                  'stream towards the goal of the movement (`goal: movement`), starts it 0.3 m '
                  'from the surface and blends it in and out over 0.5 s with the tracking law '
                  '(`onset: 0.5`): `config/stacks/table_4_4_smooth.yaml`.']
    return lines


def _tool_clearance(outcome: Any) -> float | None:
    run = outcome.run
    if not len(run.ee) or not outcome.scenario.obstacles:
        return None
    return min(em.ellipsoid_clearance(run.ee, o.at(0.0)) for o in outcome.scenario.obstacles)


def _run_line() -> str:
    """Return when, at which commit and under which load the table was made."""
    now = datetime.datetime.now(datetime.timezone.utc)
    return (f'Run: {now:%Y-%m-%d %H:%M} UTC, commit `{git_commit() or "unknown"}`, load '
            f'average {os.getloadavg()[0]:.1f} at the end on {os.cpu_count()} cores (solver '
            'times are wall clock, so they depend on it).')


def write_results(outcomes: list[Any], claims: list[Any], path: str,
                  plots: dict[str, list[str]], complete: bool) -> None:
    """Write the Markdown results file: table, acceptance, comparison, plots."""
    by_name = {o.entry.name: o for o in outcomes}
    lines = [
        "# The thesis's experiments in simulation",
        '',
        f'Produced by `{COMMAND}`' + ('' if complete else ' (a subset of the scenarios)') + ':',
        "every scenario of `config/scenarios/` runs through `hqp-dmp run`'s code path (MuJoCo "
        'UR10 in lockstep at 100 Hz, servo mode, recorded to MCAP), then is measured from its '
        'recording by `hqp_dmp.run_metrics.compute_metrics` and `hqp_dmp.experiment_metrics`. '
        'Thesis points are base_link coordinates unchanged (the UR10 stands on a 1.2 m '
        'pedestal, so z < 0 is free space).',
        '',
        _run_line(),
        '',
        HEADER,
    ]
    lines += [table_row(o) for o in outcomes]
    lines += [
        '',
        'Columns: contacts = `/sim/contacts` samples with a robot contact (with an obstacle, '
        'the environment or itself); clearance = '
        'min of `/sim/clearance` (MuJoCo ground truth, every robot geom vs every obstacle); goal '
        'error = sim tool0 to the last goal at the end; time to goal = from the first goal to '
        'the time after which tool0 stays within 1 cm of the last goal; tracking RMS = tool0 vs '
        '`/dmp/target` (tracking scenarios); |q̇| and |q̈| ratios against the limits the '
        'controller used (URDF × `velocity_scale`, `acceleration_limit`), from `/joint_states`; '
        'jerk RMS over all joints by finite differences; rebounds = times the collision-'
        "avoidance level's active set became non-empty / times an avoidance field (the "
        "stream) switched on, from `/hqp/status` (§6.3.1); safe exits = Algorithm 3's, from "
        '`/hqp/status`; solver times are wall-clock on the machine that ran them, so p99 '
        'includes scheduling noise.',
        '',
        '## Acceptance',
        '',
    ]
    for outcome in outcomes:
        lines.append(f'- {outcome.entry.number} `{outcome.entry.name}`: {_verdict(outcome)}')
    for claim in claims:
        lines.append(f'- {claim.text}: {"holds" if claim.holds else "DOES NOT HOLD"}')
    safe = [o for o in outcomes if (o.summary.get('safe_exits') or 0) > 0]
    lines.append('- safe exits: ' + (
        ', '.join(f'`{o.entry.name}` {o.summary["safe_exits"]}' for o in safe) if safe
        else 'none triggered in any scenario (the thesis needed them, §6.1)'))
    lines += ['', '## The three avoidance approaches of §6.3 (scenarios 5-7)', '',
              comparison_text(by_name), '', '## Plots', '']
    for outcome in outcomes:
        files = plots.get(outcome.entry.name, [])
        if files:
            lines.append(f'{outcome.entry.number} `{outcome.entry.name}`: ' + ' '.join(
                f'[{os.path.basename(f)}]({_relative(f, path)})' for f in files))
            lines.append('')
    os.makedirs(os.path.dirname(path) or '.', exist_ok=True)
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write('\n'.join(lines).rstrip() + '\n')


def _relative(path: str, document: str) -> str:
    start = os.path.dirname(os.path.abspath(document))
    return os.path.relpath(os.path.abspath(path), start).replace(os.sep, '/')


def outcome_line(outcome: Any) -> str:
    """Return a one-line summary of an outcome for the terminal."""
    m = outcome.metrics
    return (f'   goal error {_fmt(m.get("sim_goal_error_m"), 1000.0)} mm, clearance '
            f'{_clearance(outcome)} cm, rebounds {_rebounds(m)}, jerk RMS '
            f'{_fmt(m.get("jerk_rms_overall"))}: '
            + ('pass' if outcome.passed else 'FAIL: ' + '; '.join(outcome.failures)))


def write_plots(outcomes: Iterable[Any], docs_dir: str) -> dict[str, list[str]]:
    """Write each outcome's three plots as ``<docs_dir>/<name>_*.png``; returns them by name."""
    written = {}
    os.makedirs(docs_dir, exist_ok=True)
    for outcome in outcomes:
        name = outcome.entry.name
        scale = float(node_parameters(outcome.scenario, 'controller').get('velocity_scale', 1.0))
        files = []
        with tempfile.TemporaryDirectory() as scratch:
            for made in make_plots(outcome.run, scratch,
                                   velocity_limits=tuple(v * scale for v in VELOCITY_LIMITS)):
                base = os.path.basename(made)
                wanted = ('joint_velocities.png', 'tracking_error.png')
                if outcome.scenario.obstacles:
                    wanted += ('clearance.png',)
                if base in wanted:
                    files.append(os.path.join(docs_dir, f'{name}_{base}'))
                    shutil.move(made, files[-1])
        path = path_plot(outcome, os.path.join(docs_dir, f'{name}_path.png'))
        if path:
            files.insert(1, path)
        written[name] = files
    return written


def nominal_path(outcome: Any) -> np.ndarray | None:
    """Return the path without obstacles: the DMP's rollout, or the attractor's straight line."""
    run, scenario = outcome.run, outcome.scenario
    if not len(run.ee) or not scenario.goals:
        return None
    start, goal = run.ee[0], scenario.goals[0].position
    if _mode(outcome) != 'tracking':
        return np.linspace(start, goal, 50)
    return em.dmp_nominal_path(node_parameters(scenario, 'dmp_generator'), start, goal)


def _ellipsoid(axis: Any, obstacle: Any) -> np.ndarray:
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 20), np.linspace(0, np.pi, 10))
    unit = np.stack([np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)], axis=-1)
    points = (unit * obstacle.semi_axes) @ np.asarray(obstacle.rotation).T + obstacle.center
    axis.plot_wireframe(points[..., 0], points[..., 1], points[..., 2], color='r', lw=0.4,
                        alpha=0.5)
    return points.reshape(-1, 3)


def path_plot(outcome: Any, path: str) -> str | None:
    """Draw tool0's path, the DMP's targets and its path without obstacles (Fig. 6.14 style)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    run, scenario = outcome.run, outcome.scenario
    if not len(run.ee):
        return None
    from matplotlib.lines import Line2D
    figure = plt.figure(figsize=(9, 6.5))
    axis = figure.add_subplot(projection='3d')
    extent = [run.ee]
    nominal = nominal_path(outcome)
    if nominal is not None:
        label = 'DMP alone (no obstacle, no box)' if _mode(outcome) == 'tracking' \
            else 'straight line to the goal'
        axis.plot(*nominal.T, color='g', lw=1.5, label=label)
        extent.append(nominal)
    if _mode(outcome) == 'tracking' and len(run.target):
        axis.plot(*run.target.T, color='tab:orange', ls='--', lw=0.8, label='DMP target')
    axis.plot(*run.ee.T, color='tab:blue', lw=1.5, label='end effector')
    for i, goal in enumerate(scenario.goals):
        axis.scatter(*goal.position, marker='*', s=80, color='k',
                     label='goal' + ('s' if len(scenario.goals) > 1 else '') if i == 0 else None)
    extent += [np.array([g.position for g in scenario.goals]).reshape(-1, 3)]
    for obstacle in scenario.obstacles:
        shown = [obstacle.appear, obstacle.vanish] if obstacle.moving else [obstacle.appear]
        for t in shown:
            if t is not None:
                extent.append(_ellipsoid(axis, obstacle.at(t)))
    points = np.concatenate(extent)
    low, high = points.min(axis=0), points.max(axis=0)
    centre, half = (low + high) / 2, max(float(np.max(high - low)) / 2, 1e-3)
    for setter, c in zip((axis.set_xlim, axis.set_ylim, axis.set_zlim), centre):
        setter(c - half, c + half)
    axis.set_box_aspect((1, 1, 1))
    axis.set_xlabel('x [m]')
    axis.set_ylabel('y [m]')
    axis.set_zlabel('z [m]')
    axis.set_title(f'{outcome.entry.number} {outcome.entry.name} \u2014 '
                   f'{os.path.basename(run.path)}', fontsize=9)
    handles, labels = axis.get_legend_handles_labels()
    if scenario.obstacles:
        handles.append(Line2D([], [], color='r', lw=0.8))
        labels.append('obstacle' + ('s' if len(scenario.obstacles) > 1 else '')
                      + (' (where it appears and vanishes)' if any(o.moving for o in
                                                                   scenario.obstacles) else ''))
    # Outside the axes: inside, the legend hides part of the path.
    figure.legend(handles, labels, loc='center left', bbox_to_anchor=(0.68, 0.5), fontsize=8)
    figure.subplots_adjust(left=0.0, right=0.7)
    figure.savefig(path, dpi=90)
    plt.close(figure)
    return path
