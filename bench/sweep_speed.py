"""CPU seconds per sweep scene (direct mode) of two source trees, scene by scene, interleaved.

Run from the repository root, with the tree to compare against checked out elsewhere (e.g.
``git worktree add /tmp/base <commit>``, or a copy of the tree before a change):

    .venv/bin/python bench/sweep_speed.py --baseline /tmp/base [--scenes 8] [--duration 12]

One worker process per tree (its modules first on ``sys.path``, both on this ``.venv``) runs
``hqp_dmp.sweep.prepare_scene`` + ``run_scene`` (the campaign's direct-mode run of one scene,
what ``hqp-dmp sweep --jobs 1`` does per scene); the scenes alternate between the two workers
so that both see the same load (with ``HQP_DMP_NO_AOT=1`` both take their kernels from
numba, whatever AOT module either tree has). Per scene: the CPU time of the worker
(``time.process_time``) and its wall time; the outcome (goal error, clearance, contact steps)
and the SHA-256 of the scene's whole command list (every command's sim time and joint
velocities, as JSON: exact float reprs; hashed after the CPU time is taken) must be the same in
both trees, since the change measured is meant not to alter behaviour.
"""

import hashlib
import json
import os
import subprocess
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from results_file import command_line, machine_line, publish, report_parser  # noqa: E402

#: What must match between the trees, per scene (and the hash of its commands).
OUTCOME = ('success', 'goal_error_m', 'min_clearance_m', 'contact_steps')


def worker() -> None:
    """Run the scenes ``[seed, index, duration]`` read from stdin; one JSON line each."""
    sys.path.insert(0, os.getcwd())
    from hqp_dmp import sweep
    from hqp_dmp.sweep import prepare_scene, run_scene
    summaries = []
    run = sweep.run

    def keeping_commands(*args: object, **kwargs: object) -> dict:
        # run_scene drops the command list from the summary it returns: keep it for the hash.
        summary = run(*args, **kwargs)
        summaries.append(summary.get('commands', []))
        return summary

    sweep.run = keeping_commands
    run_scene(prepare_scene(0, 0, 1.5))  # compiles or loads the kernels: not measured
    print('ready', flush=True)
    for line in sys.stdin:
        seed, index, duration = json.loads(line)
        summaries.clear()
        cpu, wall = time.process_time(), time.perf_counter()
        row = run_scene(prepare_scene(seed, index, duration))
        result = {'cpu': time.process_time() - cpu, 'wall': time.perf_counter() - wall,
                  'obstacles': row['obstacles'], 'moving': row['moving']}
        result.update({key: row[key] for key in OUTCOME})
        result['commands_sha256'] = hashlib.sha256(
            json.dumps(summaries[-1]).encode()).hexdigest()
        print(json.dumps(result), flush=True)


def _start(tree: str) -> subprocess.Popen:
    environment = dict(os.environ, PYTHONPATH=tree)
    environment.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    environment.setdefault('OPENBLAS_NUM_THREADS', '1')
    process = subprocess.Popen([sys.executable, os.path.abspath(__file__), '--worker'], cwd=tree,
                               stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                               env=environment)
    while process.stdout.readline().strip() != 'ready':
        if process.poll() is not None:
            raise RuntimeError(f'the worker in {tree} exited')
    return process


def _ask(process: subprocess.Popen, seed: int, index: int, duration: float) -> dict:
    process.stdin.write(json.dumps([seed, index, duration]) + '\n')
    process.stdin.flush()
    while True:
        line = process.stdout.readline()
        if not line:
            raise RuntimeError('a worker exited')
        if line.startswith('{'):
            return json.loads(line)


def _environment() -> str:
    """Return the variables of the command line (HQP_DMP_NO_AOT: both trees on numba)."""
    names = ('HQP_DMP_NO_AOT', 'OPENBLAS_NUM_THREADS')
    return ' '.join(f'{name}={os.environ[name]}' for name in names if name in os.environ)


def _row(name: str, values: list[float]) -> str:
    array = np.asarray(values)
    return (f'| {name} | {np.median(array):.2f} | {np.percentile(array, 99):.2f} | '
            f'{array.mean():.2f} |')


def main() -> None:
    """Alternate the scenes between the two trees' workers; write the report."""
    parser = report_parser(__doc__, 'sweep_speed.md')
    parser.add_argument('--baseline', required=True, help='root of the tree to compare with')
    parser.add_argument('--scenes', type=int, default=8)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--duration', type=float, default=12.0, help='sim s per scene')
    parser.add_argument('--also', default='', metavar='SEED:INDEX,...',
                        help='further scenes to run after those of --seed (e.g. 67:234,67:348)')
    args = parser.parse_args()
    scenes = [(args.seed, index) for index in range(args.scenes)] + [
        tuple(int(part) for part in item.split(':')) for item in args.also.split(',') if item]
    load_before = os.getloadavg()[0]
    trees = {'baseline': os.path.abspath(args.baseline), 'this tree': ROOT}
    workers = {name: _start(tree) for name, tree in trees.items()}
    results: dict[str, list[dict]] = {name: [] for name in trees}
    for position, (seed, index) in enumerate(scenes):
        order = list(trees) if position % 2 == 0 else list(reversed(trees))
        for name in order:
            results[name].append(_ask(workers[name], seed, index, args.duration))
    for process in workers.values():
        process.stdin.close()
        process.wait()
    same = [all(a[key] == b[key] for key in OUTCOME)
            for a, b in zip(results['baseline'], results['this tree'])]
    same_commands = [a['commands_sha256'] == b['commands_sha256']
                     for a, b in zip(results['baseline'], results['this tree'])]
    ratios = [b['cpu'] / a['cpu'] for a, b in zip(results['baseline'], results['this tree'])]
    cpu = {name: [r['cpu'] for r in rows] for name, rows in results.items()}
    lines = [
        '# Sweep scenes in direct mode: CPU per scene, this tree against a baseline tree', '',
        f'Command: `{command_line(__file__, environment=_environment())}`', '',
        machine_line().replace('GC paused.', 'GC on.'),
        f' Load average {load_before:.2f} before, {os.getloadavg()[0]:.2f} after.', '',
        f'Scenes 0-{args.scenes - 1} of seed {args.seed}'
        + (f' and {args.also.replace(",", ", ")} (seed:index)' if args.also else '')
        + f', {args.duration:g} s of sim time each (and its settle time), '
        'run by `hqp_dmp.sweep.run_scene` (direct mode, as `hqp-dmp sweep --jobs 1`), the two '
        'trees alternating scene by scene in two worker processes. CPU s per scene '
        '(`time.process_time` of the worker, scene generation included); ratio = this tree / '
        'baseline on the same scene.', '',
        '| tree | median CPU s / scene | p99 | mean |', '|---|---|---|---|',
        _row('baseline', cpu['baseline']), _row('this tree', cpu['this tree']),
        _row('ratio this tree / baseline', ratios), '',
        '| seed:scene | obstacles (moving) | baseline CPU s | this tree CPU s | ratio | '
        'same outcome | commands SHA-256 (baseline; this tree if not the same) |',
        '|---|---|---|---|---|---|---|']
    for index, ((seed, scene), a, b) in enumerate(zip(scenes, results['baseline'],
                                                      results['this tree'])):
        digest = a['commands_sha256'][:16] + ('' if same_commands[index] else
                                              ' NOT ' + b['commands_sha256'][:16])
        lines.append(f'| {seed}:{scene} | {a["obstacles"]} ({a["moving"]}) | {a["cpu"]:.2f} | '
                     f'{b["cpu"]:.2f} | {b["cpu"] / a["cpu"]:.2f} | '
                     f'{"yes" if same[index] else "NO"} | {digest} |')
    mean = float(np.mean(cpu['this tree']))
    lines += ['', f'Same outcome (success, goal error, clearance, contact steps) in '
              f'{sum(same)} of {len(same)} scenes, the same command list (SHA-256) in '
              f'{sum(same_commands)}. At {mean:.2f} CPU s per scene, 500 scenes '
              f'on 2 cores (`--jobs 2`) take about {500 * mean / 2 / 60:.0f} min of CPU per '
              'core (the target: under 30 min).', '']
    publish('\n'.join(lines), args.output)


if __name__ == '__main__':
    if '--worker' in sys.argv:
        worker()
    else:
        main()
