"""UR10Sim checks contacts at every physics step, clearance only when asked (issue 17)."""

import math

from hqp_controller.obstacles import Ellipsoid
import numpy as np
from ur10_sim_bridge.sim import TIMESTEP, UR10Sim

Q_WORK = np.array([0.0, -1.2, 1.5, -1.87, -1.57, 0.0])


def _crossing_sim(mode: str) -> UR10Sim:
    """Return a sim whose tool0 sweeps through a small sphere in a few physics steps."""
    sim = UR10Sim(mode=mode, q0=Q_WORK)
    position, _ = sim.tool0_pose()
    angle = 0.2
    turn = np.array([[math.cos(angle), -math.sin(angle), 0.0],
                     [math.sin(angle), math.cos(angle), 0.0], [0.0, 0.0, 1.0]])
    sim.set_obstacles([Ellipsoid.sphere(turn @ position, 0.01, name='bead')])
    sim.set_command([3.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    return sim


def test_a_contact_between_two_reads_is_counted() -> None:
    """Stepping 200 ms at once, the arm passes through a bead: contact_steps saw it."""
    sim = _crossing_sim('kinematic')
    assert sim.contacts() == 0 and sim.contact_steps == 0
    sim.step(0.2)
    assert sim.contacts() == 0 and sim.clearance() > 0.0
    assert sim.contact_steps > 0
    stepwise = _crossing_sim('kinematic')
    touching = 0
    for _ in range(100):
        stepwise.step(TIMESTEP)
        touching += stepwise.contacts() > 0
    assert touching == sim.contact_steps
    stepwise.set_obstacles(stepwise.obstacles())
    assert stepwise.contact_steps == 0


def test_servo_contacts_per_step_match_the_reads() -> None:
    """In servo mode too, every 2 ms step is checked: the count equals stepwise reads."""
    batched, stepwise = _crossing_sim('servo'), _crossing_sim('servo')
    batched.step(0.2)
    touching = 0
    for _ in range(100):
        stepwise.step(TIMESTEP)
        touching += stepwise.contacts() > 0
    assert batched.contact_steps == touching > 0
    for a, b in zip(batched.state(), stepwise.state()):
        np.testing.assert_array_equal(a, b)
