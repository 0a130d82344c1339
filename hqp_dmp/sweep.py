"""``hqp-dmp sweep``: a seeded random-scene campaign through ``hqp-dmp run``, tabulated.

Scene ``i`` of seed ``s`` is drawn and classified by :mod:`hqp_dmp.scenes` (avoidable or not,
goal free or not), run in lockstep by :func:`run_scene` (the one place that calls
:func:`hqp_dmp.run.run`), and judged on the run summary:

* success: tool0 ends within ``SUCCESS_DISTANCE`` of the goal;
* contacts: any sim ground-truth contact step (every ``*contact_steps`` count of the summary:
  obstacles, and environment or self-contacts where the sim bridge reports them);
* blocked and reported: not a success, and the controller's last ``/hqp/status`` says the arm
  is blocked (the message or a ``blocked_by`` value);
* stuck: neither a success nor reported blocked (a silent failure).

Scenes run on a local process pool (``--jobs``, default: the cores) or on a Ray cluster
(``--ray ADDRESS``; ``pip install -r requirements-ray.txt``). Every run gets its own DDS
participant with discovery off (``ROS_AUTOMATIC_DISCOVERY_RANGE=OFF``): the nodes of one run
share one context and find each other, and parallel runs never see each other's topics.
The output directory gets ``table.md``, ``results.json`` (every scene's row) and the worst
scenes (least clearance) as ready-to-run scenario files ``worst_<k>.yaml``.
"""

import argparse
import contextlib
import functools
import json
import math
import multiprocessing
import os
import sys
import time
from typing import Any, Callable, Iterable, Iterator

from hqp_controller.robot_description import DEFAULT_ROBOT, SHIPPED
from hqp_dmp import scenes
from hqp_dmp.run import run
from hqp_dmp.scenario import package_path, Scenario
import numpy as np
import yaml

#: Goal error of a success, m.
SUCCESS_DISTANCE = 0.01
#: Order of the table's rows.
CLASSES = ('avoidable, goal free', 'avoidable, goal not free', 'unavoidable, goal free',
           'unavoidable, goal not free')
#: Wall seconds a scene may take per sim second before its run counts as stalled. A direct run
#: has no real-time duty: on a loaded machine (2 cores, 8 campaigns) a 12 s scene took up to
#: 260 s, ``hqp_dmp.run``'s default limit, and such timeouts counted as failures of the
#: controller.
WALL_PER_SIM_SECOND = 100.0
#: Environment variables a scene's run needs, passed on to Ray workers.
_RUN_ENVIRONMENT = ('AMENT_PREFIX_PATH', 'OPENBLAS_NUM_THREADS', 'ROS_DOMAIN_ID')
_workspaces: dict[str, scenes.Workspace] = {}


def prepare_scene(seed: int, index: int, duration: float = 12.0, stack: str = '',
                  robot: str = DEFAULT_ROBOT) -> dict:
    """Draw and classify scene ``index`` of ``seed``; returns the job for :func:`run_scene`.

    Returns:
        ``{'scenario': scenario data, 'classification': {...}, 'scene': {...}}``, plain data.
    """
    if robot not in _workspaces:
        _workspaces[robot] = scenes.Workspace(robot)
    workspace = _workspaces[robot]
    scene = scenes.generate_scene(seed, index, duration, stack, workspace)
    classification = scenes.classify(scene, workspace)
    return {
        'scenario': scene.to_scenario_dict(),
        'classification': {'label': classification.label,
                           'avoidable': classification.avoidable,
                           'reasons': list(classification.reasons),
                           'goal_free': classification.goal_free,
                           'start_clearance_m': classification.start_clearance},
        'scene': {'name': scene.name, 'seed': seed, 'index': index, 'mode': scene.mode,
                  'demo': scene.demo if scene.mode == 'tracking' else '',
                  'obstacles': len(scene.obstacles),
                  'moving': sum(o.moving for o in scene.obstacles),
                  'ellipsoids': sum(not o.is_sphere for o in scene.obstacles),
                  'goal_inside': scene.goal_inside},
    }


@contextlib.contextmanager
def isolated_ros() -> Iterator[None]:
    """Discovery off for the runs inside: a run's nodes share one context, nothing else."""
    previous = os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE')
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'OFF'
    try:
        yield
    finally:
        if previous is None:
            del os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE']
        else:
            os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = previous


def contact_steps(summary: dict[str, Any]) -> int:
    """Ground-truth contact steps of a run summary.

    ``/sim/contacts`` counts every kind (obstacle, environment, self): the per-kind counts
    beside it in the summary are parts of it, not additions.
    """
    return int(summary.get('contact_steps', 0))


def run_scene(job: dict) -> dict:
    """Run one prepared scene in lockstep (direct mode) and return its result row (plain data).

    Args:
        job: what :func:`prepare_scene` returns.

    Returns:
        The scene's description and classification, the run's outcome (``success``,
        ``contact_steps``, ``blocked``, ``stuck``, ...) and the run summary without its
        command list.
    """
    scenario = Scenario.from_dict(job['scenario'])
    with isolated_ros():
        summary = run(scenario, out_dir=None, record=False, direct=True,
                      wall_timeout=20.0 + WALL_PER_SIM_SECOND * scenario.duration)
    summary.pop('commands', None)
    error = summary['goal_error_m']
    success = error is not None and error <= SUCCESS_DISTANCE and not summary['stalled']
    contacts = contact_steps(summary)
    reported = not success and bool(summary.get('blocked', False))
    return {**job['scene'], **job['classification'],
            'success': success, 'goal_error_m': error,
            'min_clearance_m': summary['min_clearance_m'], 'contact_steps': contacts,
            'contact': contacts > 0, 'blocked_reported': reported,
            'stuck': not success and not reported, 'stalled': summary['stalled'],
            'status_message': summary.get('status_message', ''),
            'wall_time_s': summary['wall_time_s'], 'sim_time_s': summary['sim_time_s'],
            'summary': summary, 'scenario': job['scenario']}


def sweep_one(seed: int, index: int, duration: float, stack: str,
              robot: str = DEFAULT_ROBOT) -> dict:
    """Prepare and run scene ``index`` of ``seed`` on ``robot``."""
    return run_scene(prepare_scene(seed, index, duration, stack, robot))


def _sweep_star(arguments: tuple) -> dict:
    """Run ``sweep_one``; a scene that raises becomes an ``error`` row, not a lost campaign."""
    try:
        return sweep_one(*arguments)
    except Exception as error:  # one scene's failure, whatever it is, must not end the campaign
        seed, index = arguments[:2]
        return {'name': f'sweep_{seed}_{index:04d}', 'seed': seed, 'index': index,
                'error': f'{type(error).__name__}: {error}'}


def _worker_init(log_dir: str | None) -> None:
    """Send a pool worker's output (the nodes' logs) to a file of its own."""
    if log_dir:
        os.makedirs(log_dir, exist_ok=True)
        path = os.path.join(log_dir, f'worker_{os.getpid()}.log')
        descriptor = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        os.dup2(descriptor, 1)
        os.dup2(descriptor, 2)
        os.close(descriptor)


def run_local(tasks: list[tuple], jobs: int, log_dir: str | None = None) -> Iterator[dict]:
    """Run ``tasks`` (``sweep_one`` arguments) on a pool of ``jobs`` processes, as they finish.

    Workers are spawned, not forked: each starts rclpy and MuJoCo afresh.
    """
    context = multiprocessing.get_context('spawn')
    with context.Pool(processes=jobs, initializer=_worker_init, initargs=(log_dir,),
                      maxtasksperchild=20) as pool:
        yield from pool.imap_unordered(_sweep_star, tasks)


def run_ray(tasks: list[tuple], address: str) -> Iterator[dict]:
    """Run ``tasks`` on the Ray cluster at ``address``, one CPU each, as they finish.

    The cluster's Python must have this package installed (as ``make setup`` does); the
    environment the runs need (``_RUN_ENVIRONMENT``) is passed to its workers.
    """
    import ray
    env_vars = {name: os.environ[name] for name in _RUN_ENVIRONMENT if name in os.environ}
    ray.init(address=address, runtime_env={'env_vars': env_vars}, log_to_driver=False)
    try:
        remote = ray.remote(num_cpus=1)(_sweep_star)
        pending = [remote.remote(task) for task in tasks]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            yield ray.get(done[0])
    finally:
        ray.shutdown()


def _percentile(values: list[float], q: float) -> float | None:
    return float(np.percentile(values, q)) if values else None


def tabulate(results: Iterable[dict]) -> dict[str, dict[str, Any]]:
    """Count outcomes per class (``CLASSES``) and over all scenes.

    Returns:
        Row name -> ``scenes``, ``success``, ``contacts`` (scenes with any contact), ``stuck``,
        ``blocked_reported``, ``stalled``, and the min clearance's ``min``, ``p5`` and
        ``median`` over the row's scenes (m, None without scenes).
    """
    results = list(results)
    table = {}
    for label in CLASSES + ('all',):
        rows = [r for r in results if label in ('all', r['label'])]
        clearances = [r['min_clearance_m'] for r in rows
                      if r['min_clearance_m'] is not None and math.isfinite(r['min_clearance_m'])]
        table[label] = {
            'scenes': len(rows),
            'success': sum(r['success'] for r in rows),
            'contacts': sum(r['contact'] for r in rows),
            'stuck': sum(r['stuck'] for r in rows),
            'blocked_reported': sum(r['blocked_reported'] for r in rows),
            'stalled': sum(r['stalled'] for r in rows),
            'clearance_min': min(clearances) if clearances else None,
            'clearance_p5': _percentile(clearances, 5),
            'clearance_median': _percentile(clearances, 50),
        }
    return table


def worst(results: Iterable[dict], count: int) -> list[dict]:
    """Return the ``count`` scenes of least clearance (deepest contact first), then error."""
    def key(row: dict) -> tuple:
        clearance = row['min_clearance_m']
        return (math.inf if clearance is None else clearance, -(row['goal_error_m'] or 0.0))
    return sorted(results, key=key)[:count]


def _cm(value: float | None) -> str:
    return 'n/a' if value is None else f'{100.0 * value:.1f}'


def format_table(table: dict[str, dict[str, Any]]) -> str:
    """Render the table as markdown (clearances in cm)."""
    lines = ['| class | scenes | success (goal < 1 cm) | contacts | stuck | blocked & reported '
             '| clearance min / p5 / median (cm) |',
             '|---|---:|---:|---:|---:|---:|---|']
    for label, row in table.items():
        lines.append(f'| {label} | {row["scenes"]} | {row["success"]} | {row["contacts"]} | '
                     f'{row["stuck"]} | {row["blocked_reported"]} | '
                     f'{_cm(row["clearance_min"])} / {_cm(row["clearance_p5"])} / '
                     f'{_cm(row["clearance_median"])} |')
    return '\n'.join(lines)


def _json_value(value: Any) -> Any:
    """Plain JSON: non-finite floats become null, numpy scalars plain numbers."""
    if isinstance(value, dict):
        return {k: _json_value(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_value(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_worst(rows: list[dict], out_dir: str) -> list[str]:
    """Write each row's scenario as ``worst_<k>.yaml`` (k from 1, worst first); their paths."""
    paths = []
    for k, row in enumerate(rows, start=1):
        path = os.path.join(out_dir, f'worst_{k}.yaml')
        header = (f'# hqp-dmp sweep: worst scene {k} ({row["name"]}, {row["label"]}): '
                  f'min clearance {_cm(row["min_clearance_m"])} cm, goal error '
                  f'{_cm(row["goal_error_m"])} cm, {row["contact_steps"]} contact steps.\n'
                  f'# Rerun: hqp-dmp run {path}\n')
        with open(path, 'w', encoding='utf-8') as stream:
            stream.write(header)
            yaml.safe_dump(_json_value(row['scenario']), stream, sort_keys=False,
                           default_flow_style=None)
        paths.append(path)
    return paths


def sweep(count: int, seed: int, out_dir: str, jobs: int | None = None,
          ray_address: str | None = None, stack: str = '', duration: float = 12.0,
          worst_count: int = 5, progress: Callable[[str], None] | None = None,
          robot: str = DEFAULT_ROBOT) -> dict:
    """Run a campaign of ``count`` scenes and write its table, results and worst scenes.

    Args:
        count: number of scenes (0 .. count - 1).
        seed: campaign seed.
        out_dir: output directory (created).
        jobs: local worker processes (default: the cores); 1 runs in this process.
        ray_address: run on this Ray cluster instead.
        stack: controller stack preset for every scene ('' for the configured default).
        duration: sim time of each scene, s.
        worst_count: how many worst scenes to write as scenario files.
        progress: called with a line per finished scene.
        robot: the arm of every scene (a shipped robot's name).

    Returns:
        ``{'meta': ..., 'table': ..., 'results': [rows], 'worst': [paths], 'errors': [rows]}``;
        a scene that raised is an error row (``name``, ``index``, ``error``), not in the table.
    """
    if count < 1:
        raise ValueError(f'count must be >= 1, got {count}')
    if not duration > 1.0:
        raise ValueError(f'duration must be > 1 s, got {duration}')
    jobs = jobs or os.cpu_count() or 1
    os.makedirs(out_dir, exist_ok=True)
    tasks = [(seed, index, float(duration), stack, robot) for index in range(count)]
    started = time.monotonic()
    if ray_address:
        stream = run_ray(tasks, ray_address)
    elif jobs == 1:
        stream = map(_sweep_star, tasks)
    else:
        stream = run_local(tasks, jobs, os.path.join(out_dir, 'logs'))
    results, errors = [], []
    for row in stream:
        if 'error' in row:
            errors.append(row)
            if progress:
                progress(f'[{len(results) + len(errors)}/{count}] {row["name"]}: ERROR '
                         f'{row["error"]}')
            continue
        results.append(row)
        if progress:
            progress(f'[{len(results) + len(errors)}/{count}] {row["name"]} {row["label"]}, '
                     f'{row["mode"]}: '
                     f'{"success" if row["success"] else "FAIL"}, clearance '
                     f'{_cm(row["min_clearance_m"])} cm, error {_cm(row["goal_error_m"])} cm'
                     + (', CONTACT' if row['contact'] else '')
                     + (', blocked' if row['blocked_reported'] else ''))
    wall = time.monotonic() - started
    results.sort(key=lambda row: row['index'])
    errors.sort(key=lambda row: row['index'])
    table = tabulate(results)
    worst_rows = worst(results, worst_count)
    worst_paths = write_worst(worst_rows, out_dir)
    meta = {'scenes': count, 'seed': seed, 'stack': stack or 'default', 'duration_s': duration,
            'robot': robot,
            'runner': f'ray {ray_address}' if ray_address else f'{jobs} local process(es)',
            'wall_time_s': wall, 'wall_time_per_scene_s': wall / count, 'errors': errors}
    with open(os.path.join(out_dir, 'results.json'), 'w', encoding='utf-8') as stream:
        json.dump(_json_value({'meta': meta, 'table': table, 'worst': worst_paths,
                               'results': results}), stream, indent=1)
    with open(os.path.join(out_dir, 'table.md'), 'w', encoding='utf-8') as stream:
        stream.write(format_report(meta, table, worst_rows, worst_paths) + '\n')
    return {'meta': meta, 'table': table, 'results': results, 'worst': worst_paths,
            'errors': errors}


def format_report(meta: dict, table: dict, worst_rows: list[dict],
                  worst_paths: list[str]) -> str:
    """Render the markdown report: command, table, worst scenes (rows and their files)."""
    command = (f'hqp-dmp sweep --scenes {meta["scenes"]} --seed {meta["seed"]} '
               f'--duration {meta["duration_s"]:g}'
               + ('' if meta['stack'] == 'default' else f' --stack {meta["stack"]}')
               + ('' if meta.get('robot', DEFAULT_ROBOT) == DEFAULT_ROBOT
                  else f' --robot {meta["robot"]}'))
    lines = [f'# hqp-dmp sweep: {meta["scenes"]} scenes, seed {meta["seed"]}', '',
             f'`{command}`: stack {meta["stack"]}, {meta["duration_s"]:g} s of sim time each, '
             f'{meta["runner"]}, {meta["wall_time_s"]:.0f} s wall '
             f'({meta["wall_time_per_scene_s"]:.1f} s per scene).', '',
             'Success: tool0 within 1 cm of the goal at the end. Contacts: scenes with any sim '
             'ground-truth contact. Blocked & reported: failed, and the last /hqp/status says '
             'blocked. Stuck: failed without saying so.', '',
             format_table(table), '']
    if meta['errors']:
        lines += [f'{len(meta["errors"])} scene(s) did not run (not in the table):', '']
        lines += [f'- {row["name"]}: {row["error"]}' for row in meta['errors']]
        lines.append('')
    lines += ['## Worst scenes (least clearance)', '']
    for path, row in zip(worst_paths, worst_rows):
        lines.append(f'- `{os.path.basename(path)}` ({row["name"]}, {row["label"]}, '
                     f'{row["mode"]}, {row["obstacles"]} obstacles, {row["moving"]} moving): '
                     f'clearance {_cm(row["min_clearance_m"])} cm, goal error '
                     f'{_cm(row["goal_error_m"])} cm, last status "{row["status_message"]}"')
    return '\n'.join(lines)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='hqp-dmp sweep', description='Run seeded random scenes in lockstep and tabulate '
        'success, contacts, stuck and blocked runs per class; write the worst as scenarios.')
    parser.add_argument('--scenes', type=int, default=20, metavar='N', help='number of scenes')
    parser.add_argument('--seed', type=int, default=0, metavar='S', help='campaign seed')
    parser.add_argument('--jobs', type=int, metavar='J',
                        help='local worker processes (default: the cores)')
    parser.add_argument('--ray', metavar='ADDRESS',
                        help='run on the Ray cluster at ADDRESS (host:port) instead')
    parser.add_argument('--out', metavar='DIR', default=os.path.join('runs', 'sweep'),
                        help='output directory (default runs/sweep)')
    parser.add_argument('--stack', metavar='NAME', default='',
                        help='controller stack preset (default: config/controller.yaml)')
    parser.add_argument('--duration', type=float, default=12.0, metavar='S',
                        help='sim seconds per scene (default 12)')
    parser.add_argument('--robot', default=DEFAULT_ROBOT, choices=sorted(SHIPPED),
                        help=f'the arm of every scene (default {DEFAULT_ROBOT})')
    parser.add_argument('--worst', type=int, default=5, metavar='K',
                        help='worst scenes to write as scenario files (default 5)')
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run ``hqp-dmp sweep`` with ``argv``; returns the exit code."""
    options = _parser().parse_args(sys.argv[1:] if argv is None else argv)
    problems = [text for bad, text in (
        (options.scenes < 1, '--scenes must be >= 1'),
        (options.jobs is not None and options.jobs < 1, '--jobs must be >= 1'),
        (not options.duration > 1.0, '--duration must be > 1 s'),
        (options.worst < 0, '--worst must be >= 0')) if bad]
    if problems:
        print(f'hqp-dmp sweep: {problems[0]}', file=sys.stderr)
        return 2
    if options.stack and not os.path.exists(
            package_path('config', 'stacks', options.stack + '.yaml')):
        print(f'hqp-dmp sweep: no stack preset {options.stack!r} in config/stacks',
              file=sys.stderr)
        return 2
    if options.ray:
        try:
            import ray  # noqa: F401
        except ImportError:
            print('hqp-dmp sweep: --ray needs ray: pip install -r requirements-ray.txt',
                  file=sys.stderr)
            return 2
    outcome = sweep(options.scenes, options.seed, options.out, jobs=options.jobs,
                    ray_address=options.ray, stack=options.stack, duration=options.duration,
                    worst_count=options.worst, progress=functools.partial(print, flush=True),
                    robot=options.robot)
    print(format_table(outcome['table']))
    for row in outcome['errors']:
        print(f'{row["name"]} did not run: {row["error"]}', file=sys.stderr)
    print(f'wrote {os.path.join(options.out, "table.md")}, results.json and '
          f'{len(outcome["worst"])} worst scene file(s)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
