"""``hqp-dmp sweep``: a seeded random-scene campaign through ``hqp-dmp run``, tabulated.

Scene ``i`` of seed ``s`` is drawn and classified by :mod:`hqp_dmp.scenes` (avoidable or not,
goal free or not), run in lockstep by :func:`run_scene` (the one place that calls
:func:`hqp_dmp.run.run`), and judged on the run summary:

* success: tool0 ends within ``SUCCESS_DISTANCE`` of the goal;
* contacts: any sim ground-truth contact step (every ``*contact_steps`` count of the summary:
  obstacles, and environment or self-contacts where the sim bridge reports them);
* blocked and reported: not a success, and the controller's last ``/hqp/status`` says the arm
  is blocked (the message or a ``blocked_by`` value);
* approaching: neither, and tool0 still got ``SUCCESS_DISTANCE`` closer to the goal over the
  last second of statuses (``approach_last_second_m``): a failure within the run's duration,
  which neither the status nor this table calls a block;
* stuck: none of these (a silent failure).

Each scene runs for its ``duration`` (what the scene is drawn for: the DMP's tau is half of it,
moving obstacles cross the path within it) and then ``settle`` seconds more (default half the
duration), during which the moving obstacles keep going and every contact counts: an arm that
was blocked in a local minimum gets the time to plan a detour and follow it
(``hqp_controller.detour``) before it is judged.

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
from hqp_dmp.run_summary import json_value
from hqp_dmp.scenario import package_path, Scenario
from hqp_dmp.sweep_table import (CLASSES, cm, format_report, format_table, tabulate, worst,
                                 write_worst)

__all__ = ['CLASSES', 'contact_steps', 'format_report', 'format_table', 'isolated_ros', 'main',
           'prepare_scene', 'run_local', 'run_ray', 'run_scene', 'settle_time', 'SUCCESS_DISTANCE',
           'sweep', 'sweep_one', 'tabulate', 'worst', 'write_worst']

#: Goal error of a success, m.
SUCCESS_DISTANCE = 0.01
#: The default ``settle`` time after a scene's duration, as a share of the duration.
SETTLE_FRACTION = 0.5
#: Wall seconds a scene may take per sim second before its run counts as stalled. A direct run
#: has no real-time duty: on a loaded machine (2 cores, 8 campaigns) a 12 s scene took up to
#: 260 s, ``hqp_dmp.run``'s default limit, and such timeouts counted as failures of the
#: controller.
WALL_PER_SIM_SECOND = 100.0
#: Environment variables a scene's run needs, passed on to Ray workers.
_RUN_ENVIRONMENT = ('AMENT_PREFIX_PATH', 'OPENBLAS_NUM_THREADS', 'ROS_DOMAIN_ID')
_workspaces: dict[str, scenes.Workspace] = {}


def prepare_scene(seed: int, index: int, duration: float = 12.0, stack: str = '',
                  robot: str = DEFAULT_ROBOT, settle: float | None = None) -> dict:
    """Draw and classify scene ``index`` of ``seed``; returns the job for :func:`run_scene`.

    The scene is drawn for ``duration`` s and run for ``settle`` s more (default
    ``SETTLE_FRACTION`` of the duration).

    Returns:
        ``{'scenario': scenario data, 'classification': {...}, 'scene': {...}}``, plain data.
    """
    if robot not in _workspaces:
        _workspaces[robot] = scenes.Workspace(robot)
    workspace = _workspaces[robot]
    scene = scenes.generate_scene(seed, index, duration, stack, workspace)
    classification = scenes.classify(scene, workspace)
    scenario = scene.to_scenario_dict()
    scenario['duration'] = scene.duration + settle_time(duration, settle)
    return {
        'scenario': scenario,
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
    approaching = (not success and not reported
                   and (summary.get('approach_last_second_m') or 0.0) >= SUCCESS_DISTANCE)
    return {**job['scene'], **job['classification'],
            'success': success, 'goal_error_m': error,
            'min_clearance_m': summary['min_clearance_m'], 'contact_steps': contacts,
            'contact': contacts > 0, 'blocked_reported': reported,
            'approaching': approaching,
            'stuck': not success and not reported and not approaching,
            'stalled': summary['stalled'],
            'status_message': summary.get('status_message', ''),
            'wall_time_s': summary['wall_time_s'], 'sim_time_s': summary['sim_time_s'],
            'summary': summary, 'scenario': job['scenario']}


def settle_time(duration: float, settle: float | None) -> float:
    """Return the time, s, a scene drawn for ``duration`` s runs on after it (``settle`` if given).

    Raises:
        ValueError: a negative or non-finite ``settle``.
    """
    if settle is None:
        return SETTLE_FRACTION * float(duration)
    if not 0.0 <= settle < float('inf'):
        raise ValueError(f'settle must be a finite number >= 0 s, got {settle}')
    return float(settle)


def sweep_one(seed: int, index: int, duration: float, stack: str,
              robot: str = DEFAULT_ROBOT, settle: float | None = None) -> dict:
    """Prepare and run scene ``index`` of ``seed`` on ``robot``."""
    return run_scene(prepare_scene(seed, index, duration, stack, robot, settle))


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


def sweep(count: int, seed: int, out_dir: str, jobs: int | None = None,
          ray_address: str | None = None, stack: str = '', duration: float = 12.0,
          worst_count: int = 5, progress: Callable[[str], None] | None = None,
          robot: str = DEFAULT_ROBOT, settle: float | None = None) -> dict:
    """Run a campaign of ``count`` scenes and write its table, results and worst scenes.

    Args:
        count: number of scenes (0 .. count - 1).
        seed: campaign seed.
        out_dir: output directory (created).
        jobs: local worker processes (default: the cores); 1 runs in this process.
        ray_address: run on this Ray cluster instead.
        stack: controller stack preset for every scene ('' for the configured default).
        duration: sim time each scene is drawn for, s.
        worst_count: how many worst scenes to write as scenario files.
        progress: called with a line per finished scene.
        robot: the arm of every scene (a shipped robot's name).
        settle: sim time each scene runs on after ``duration``, s (default
            ``SETTLE_FRACTION`` of it).

    Returns:
        ``{'meta': ..., 'table': ..., 'results': [rows], 'worst': [paths], 'errors': [rows]}``;
        a scene that raised is an error row (``name``, ``index``, ``error``), not in the table.
    """
    if count < 1:
        raise ValueError(f'count must be >= 1, got {count}')
    if not duration > 1.0:
        raise ValueError(f'duration must be > 1 s, got {duration}')
    settle = settle_time(duration, settle)
    jobs = jobs or os.cpu_count() or 1
    os.makedirs(out_dir, exist_ok=True)
    tasks = [(seed, index, float(duration), stack, robot, settle) for index in range(count)]
    started = time.monotonic()
    results, errors = _collect(_rows(tasks, jobs, ray_address, out_dir), count, progress)
    wall = time.monotonic() - started
    table = tabulate(results)
    worst_rows = worst(results, worst_count)
    worst_paths = write_worst(worst_rows, out_dir)
    meta = {'scenes': count, 'seed': seed, 'stack': stack or 'default', 'duration_s': duration,
            'settle_s': settle,
            'robot': robot,
            'runner': f'ray {ray_address}' if ray_address else f'{jobs} local process(es)',
            'wall_time_s': wall, 'wall_time_per_scene_s': wall / count, 'errors': errors}
    _write_outputs(out_dir, meta, table, results, worst_rows, worst_paths)
    return {'meta': meta, 'table': table, 'results': results, 'worst': worst_paths,
            'errors': errors}


def _rows(tasks: list[tuple], jobs: int, ray_address: str | None,
          out_dir: str) -> Iterable[dict]:
    """Scene rows of ``tasks`` as they finish: on Ray, in this process (1 job) or a pool."""
    if ray_address:
        return run_ray(tasks, ray_address)
    if jobs == 1:
        return map(_sweep_star, tasks)
    return run_local(tasks, jobs, os.path.join(out_dir, 'logs'))


def _collect(rows: Iterable[dict], count: int,
             progress: Callable[[str], None] | None) -> tuple[list[dict], list[dict]]:
    """Split finished ``rows`` into results and error rows, each in scene order.

    ``progress`` gets a line per row (of ``count``) as it finishes.
    """
    results, errors = [], []
    for row in rows:
        (errors if 'error' in row else results).append(row)
        if progress:
            progress(f'[{len(results) + len(errors)}/{count}] {_progress_line(row)}')
    results.sort(key=lambda row: row['index'])
    errors.sort(key=lambda row: row['index'])
    return results, errors


def _progress_line(row: dict) -> str:
    """One finished scene in words: its class, mode and outcome (or its error)."""
    if 'error' in row:
        return f'{row["name"]}: ERROR {row["error"]}'
    return (f'{row["name"]} {row["label"]}, {row["mode"]}: '
            f'{"success" if row["success"] else "FAIL"}, clearance '
            f'{cm(row["min_clearance_m"])} cm, error {cm(row["goal_error_m"])} cm'
            + (', CONTACT' if row['contact'] else '')
            + (', blocked' if row['blocked_reported'] else '')
            + (', approaching' if row.get('approaching') else ''))


def _write_outputs(out_dir: str, meta: dict, table: dict, results: list[dict],
                   worst_rows: list[dict], worst_paths: list[str]) -> None:
    """Write ``results.json`` (meta, table, worst files, every row) and ``table.md``."""
    with open(os.path.join(out_dir, 'results.json'), 'w', encoding='utf-8') as stream:
        json.dump(json_value({'meta': meta, 'table': table, 'worst': worst_paths,
                              'results': results}), stream, indent=1)
    with open(os.path.join(out_dir, 'table.md'), 'w', encoding='utf-8') as stream:
        stream.write(format_report(meta, table, worst_rows, worst_paths) + '\n')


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
                        help='sim seconds each scene is drawn for (default 12)')
    parser.add_argument('--settle', type=float, metavar='S',
                        help='sim seconds each scene runs on after its duration (default '
                        f'{SETTLE_FRACTION:g} of the duration)')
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
        (not 1.0 < options.duration < math.inf, '--duration must be a finite number > 1 s'),
        (options.settle is not None and not 0.0 <= options.settle < math.inf,
         '--settle must be a finite number >= 0 s'),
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
                    robot=options.robot, settle=options.settle)
    print(format_table(outcome['table']))
    for row in outcome['errors']:
        print(f'{row["name"]} did not run: {row["error"]}', file=sys.stderr)
    print(f'wrote {os.path.join(options.out, "table.md")}, results.json and '
          f'{len(outcome["worst"])} worst scene file(s)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
