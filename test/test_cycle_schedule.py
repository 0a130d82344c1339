"""The wall-clock control loop's deadlines: missed cycles caught up, bounded, counted (issue 9)."""

import math

from hqp_controller.cycle_schedule import CycleSchedule
import numpy as np
import pytest

PERIOD = 0.01


def test_on_time_calls_run_one_cycle_each() -> None:
    schedule = CycleSchedule(PERIOD, max_catch_up=5)
    runs = [schedule.due(100.0 + k * PERIOD + 0.002) for k in range(50)]
    assert runs == [1] * 50
    assert schedule.stats.stalls == schedule.stats.caught_up == schedule.stats.skipped == 0
    assert schedule.stats.cycles == 50


def test_a_stall_is_caught_up_then_the_grid_is_kept() -> None:
    schedule = CycleSchedule(PERIOD, max_catch_up=5)
    assert schedule.due(0.0) == 1
    # 3.5 periods late for the deadline at 0.01 s: that cycle and the three after it are due.
    assert schedule.due(0.01 + 3.5 * PERIOD) == 4
    # The next deadline is still on the grid (0.05 s), not 10 ms after the late call.
    assert schedule.due(0.0501) == 1
    assert schedule.stats.stalls == 1
    assert schedule.stats.caught_up == 3
    assert schedule.stats.skipped == 0
    assert schedule.stats.worst_lateness == pytest.approx(3.5 * PERIOD)


def test_a_stall_longer_than_the_cap_is_skipped_and_counted() -> None:
    schedule = CycleSchedule(PERIOD, max_catch_up=2)
    schedule.due(0.0)
    assert schedule.due(0.01 + 7.2 * PERIOD) == 3
    assert schedule.stats.caught_up == 2
    assert schedule.stats.skipped == 5
    assert schedule.due(0.0905) == 1


def test_without_catch_up_missed_cycles_are_dropped_like_a_timer() -> None:
    schedule = CycleSchedule(PERIOD, max_catch_up=0)
    schedule.due(0.0)
    assert schedule.due(0.045) == 1
    assert schedule.stats.skipped == 3 and schedule.stats.caught_up == 0


def test_an_early_call_runs_nothing() -> None:
    schedule = CycleSchedule(PERIOD, max_catch_up=5)
    schedule.due(0.0)
    assert schedule.due(0.004) == 0
    assert schedule.due(0.0095) == 1
    assert schedule.stats.cycles == 2


@pytest.mark.parametrize('seed', range(20))
def test_every_deadline_is_run_or_skipped_once_and_none_early(seed: int) -> None:
    rng = np.random.default_rng(seed)
    cap = int(rng.integers(0, 16))
    schedule = CycleSchedule(PERIOD, max_catch_up=cap)
    start = float(rng.uniform(0.0, 1e5))
    now, run = start, schedule.due(start)
    for _ in range(400):
        # Mostly on time with jitter; sometimes a stall of up to 12 periods, as on this VM.
        if rng.random() < 0.05:
            now += PERIOD * float(rng.uniform(1.0, 12.0))
        else:
            now += PERIOD * float(rng.uniform(0.6, 1.4))
        n = schedule.due(now)
        assert 0 <= n <= 1 + cap
        run += n
        stats = schedule.stats
        elapsed = int(math.floor((now - start) / PERIOD + 1e-9)) + 1
        # Every deadline passed was run or skipped exactly once; only a call less than half a
        # period early may take the next one.
        assert run == stats.cycles
        assert elapsed <= stats.cycles + stats.skipped <= elapsed + 1
        assert stats.caught_up <= cap * stats.stalls
    if cap >= 14:
        assert schedule.stats.skipped == 0


def test_bad_arguments_are_refused() -> None:
    with pytest.raises(ValueError, match='period'):
        CycleSchedule(0.0, 5)
    with pytest.raises(ValueError, match='period'):
        CycleSchedule(math.nan, 5)
    with pytest.raises(ValueError, match='max_catch_up'):
        CycleSchedule(PERIOD, -1)
