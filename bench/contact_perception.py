"""Is perception in a graph contact? Rerun a stored row with the controller's obstacles replaced.

``rerun_rows.py`` reruns a campaign row through the real lockstep graph (``hqp_dmp.sweep``);
this does the same with ``Controller.step`` handed, instead of the tracker's obstacles, the
scenario's true ones (``ScenarioObstacle.at``) in one of these forms:

* ``tracker``: what the tracker gave (nothing replaced; the reference run).
* ``truth``: the true obstacles at the tick's time, no margin.
* ``lagged``: the true obstacles one control period old, no margin.
* ``margin=M``: the true obstacles at the tick's time, each moving one grown by M m.

and, in every run, compares the tracker's (or the replacement's) obstacles with the truth tick by
tick: the largest distance between a handed-out centre and the true one beyond its margin, and
the largest velocity error. Prints one line per form. A contact that stays under ``truth`` but
changes with a few mm of ``margin`` is the controller's sensitivity, not a perception error.

Usage (from the repository root, the environment of ``hqp-dmp sweep``)::

    .venv/bin/python bench/contact_perception.py \
        --rows bench/results/campaign67/rows_18bb79a.jsonl --index 36 \
        tracker truth lagged margin=0.001 margin=0.0032 margin=0.006
"""

import argparse
from dataclasses import replace
import json
from typing import Any

from hqp_controller.controller import Controller
from hqp_controller.obstacles import Ellipsoid
from hqp_dmp import sweep
from hqp_dmp.scenario import Scenario
import numpy as np
from rerun_rows import job_of

#: Control period of the sweep's graph, s.
PERIOD = 0.01


def true_obstacles(scenario: Scenario, t: float, grow: float = 0.0) -> list[Ellipsoid]:
    """Return the scenario's obstacles at ``t`` (s), named as the tracker names them.

    Args:
        scenario: the scene.
        t: time, s.
        grow: margin, m, given to each moving obstacle.
    """
    return [replace(o.at(t), name=f'scenario/{i}',
                    margin=grow if o.at(t).velocity.any() else 0.0)
            for i, o in enumerate(scenario.obstacles) if o.present(t)]


def replacement(form: str, scenario: Scenario, now: float,
                given: list[Ellipsoid]) -> list[Ellipsoid]:
    """Return the obstacles the controller is handed at ``now`` (s) under ``form``."""
    if form == 'tracker':
        return given
    if form == 'truth':
        return true_obstacles(scenario, now)
    if form == 'lagged':
        return true_obstacles(scenario, max(now - PERIOD, 0.0))
    if form.startswith('margin='):
        return true_obstacles(scenario, now, float(form.split('=', 1)[1]))
    raise ValueError(f'unknown form {form!r}')


def run_form(row: dict, form: str) -> dict[str, Any]:
    """Run ``row``'s scene under ``form``; return its result and the perception errors, m, m/s."""
    scenario = Scenario.from_dict(row['scenario'])
    errors = {'position_m': 0.0, 'velocity_m_s': 0.0}
    step = Controller.step

    def observed(self: Controller, q: np.ndarray, reference: Any, obstacles: list,
                 now: float, *args: Any, **kwargs: Any) -> Any:
        handed = replacement(form, scenario, now, obstacles)
        truth = {o.name: o for o in true_obstacles(scenario, now)}
        for obstacle in handed:
            true = truth.get(obstacle.name)
            if true is not None:
                gap = float(np.linalg.norm(obstacle.center - true.center)) - obstacle.margin
                errors['position_m'] = max(errors['position_m'], gap)
                errors['velocity_m_s'] = max(errors['velocity_m_s'], float(
                    np.linalg.norm(obstacle.velocity - true.velocity)))
        return step(self, q, reference, handed, now, *args, **kwargs)

    Controller.step = observed
    try:
        result = sweep.run_scene(job_of(row))
    finally:
        Controller.step = step
    return {'form': form, 'min_clearance_m': result['min_clearance_m'],
            'contact_steps': result['contact_steps'], 'success': result['success'], **errors}


def main() -> None:
    """Run every form of the command line on the row, one line each."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--rows', required=True, help='JSONL of sweep result rows')
    parser.add_argument('--index', type=int, required=True, help='scene index')
    parser.add_argument('forms', nargs='+', help='tracker, truth, lagged, margin=M')
    options = parser.parse_args()
    with open(options.rows, encoding='utf-8') as stream:
        row = next(r for r in map(json.loads, stream) if r['index'] == options.index)
    for form in options.forms:
        out = run_form(row, form)
        print(f"{row['name']} {form:14s} clearance {100 * out['min_clearance_m']:6.2f} cm, "
              f"contact steps {out['contact_steps']:4d}, success {out['success']}, "
              f"uncovered position {100 * out['position_m']:.2f} cm, velocity error "
              f"{out['velocity_m_s']:.3f} m/s", flush=True)


if __name__ == '__main__':
    main()
