"""The closed loop of ``bench/tick.py``, shared by its cases: scene, target, paired timing.

The UR10, the Table 4.4 stack and two overlapping spheres that a target moving at 100 Hz passes
through, so that avoidance rows and the stream switch on and off; the loop is integrated
kinematically (q += qd dt). The garbage collector is paused while timing.
"""

import gc
import os
import sys
import time
from typing import Callable, Dict, Iterator, List, Tuple

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from hqp_controller.controller import Controller  # noqa: E402
from hqp_controller.obstacles import Ellipsoid  # noqa: E402
from hqp_controller.targets import Target  # noqa: E402
import numpy as np  # noqa: E402

SPHERES = [Ellipsoid.sphere((0.9, 0.1, 0.2), 0.15, name='outer'),
           Ellipsoid.sphere((0.7, 0.1, 0.2), 0.15, name='inner')]
START = np.array([0.8, -0.3, 0.3])
SEED = np.array([0.0, -1.2, 1.5, -1.87, -1.57, 0.0])
PERIOD = 8.0


def target_at(t: float) -> Target:
    """Target sweeping y between -0.3 and 0.5 m through the spheres, period 8 s."""
    phase = 2.0 * np.pi * t / PERIOD
    position = START + np.array([0.0, 0.4 * (1.0 - np.cos(phase)), 0.0])
    velocity = np.array([0.0, 0.4 * np.sin(phase) * 2.0 * np.pi / PERIOD, 0.0])
    return Target(position, velocity)


def stats(samples: List[float]) -> Dict[str, float]:
    values = np.asarray(samples, dtype=float)
    return {'median': float(np.median(values)), 'p99': float(np.percentile(values, 99)),
            'mean': float(np.mean(values))}


def paired_ticks(controller: Controller, obstacles: List[Ellipsoid],
                 baseline: Callable[[np.ndarray, object, float], object], ticks: int,
                 warmup: int) -> Iterator[Tuple[object, float, float]]:
    """Run the closed loop, timing ``controller`` and then ``baseline`` at the same state.

    Yields, for each tick after ``warmup``: the controller's output and both times, µs.
    """
    dt = controller.dt
    q = controller.robot.inverse_position(START, SEED)
    gc.disable()
    try:
        for k in range(warmup + ticks):
            t = k * dt
            target = target_at(t)
            started = time.perf_counter_ns()
            output = controller.step(q, target, obstacles, t)
            middle = time.perf_counter_ns()
            baseline(q, target, t)
            ended = time.perf_counter_ns()
            if k >= warmup:
                yield output, (middle - started) / 1e3, (ended - middle) / 1e3
            q = q + output.command * dt
    finally:
        gc.enable()
