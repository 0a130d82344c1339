"""UR10Sim checks contacts at every physics step, clearance only when asked (issue 17)."""

import math

from hqp_controller.obstacles import Ellipsoid
import mujoco
import numpy as np
import pytest
from ur10_sim_bridge.sim import TIMESTEP, UR10Sim

Q_WORK = np.array([0.0, -1.2, 1.5, -1.87, -1.57, 0.0])
# A posture where the forearm's hull touches the wrist_2 link's.
SELF_CONTACT = np.array([0.68, -2.35, -0.8, -4.29, 0.0, 2.06])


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


def test_a_contact_lasting_one_physics_step_is_counted() -> None:
    """A bead crossing a link at 100 m/s touches it at one 2 ms step only: it is counted."""
    for mode in ('kinematic', 'servo'):
        sim = UR10Sim(mode=mode, q0=Q_WORK)
        model, data = sim.model, sim.data
        link = model.body('wrist_3_link').id
        geom = next(g for g in range(model.ngeom)
                    if model.geom_bodyid[g] == link and model.geom_contype[g])
        # World to base_link: the pedestal height, from tool0's two poses.
        offset = data.site_xpos[model.site('tool0').id] - sim.tool0_pose()[0]
        speed, steps = 100.0, 50
        centre = data.geom_xpos[geom] - offset
        # Along y, clear of the other links.
        start = centre - np.array([0.0, speed * steps * TIMESTEP, 0.0])
        sim.set_obstacles([Ellipsoid.sphere(start, 0.01, velocity=(0.0, speed, 0.0),
                                            name='bead')])
        sim.step(0.2)
        # 20 cm per step: the steps before and after are far outside the link's hull; no
        # read happens at the step of the contact.
        assert sim.contact_steps == 1, mode
        assert sim.contacts() == 0 and sim.clearance() > 0.05, mode
        # The named pairs are checked at every step in servo mode, at the end in kinematic mode.
        named = ('wrist_3_link', 'bead', 'obstacle') in sim.contact_pairs()
        assert named == (mode == 'servo'), (mode, sim.contact_pairs())


@pytest.mark.parametrize('mode', ['servo', 'kinematic'])
def test_bounded_contacts_equal_the_full_check_at_every_step(mode: str) -> None:
    """Seeded motion through obstacles: the same contacts, counts and clearance at every step.

    The reference runs the detector and the gap count at every physics step (the computation
    before the distance bounds); its clearance is the minimum over every pair.
    """
    rng = np.random.default_rng(3)
    obstacles = [Ellipsoid.sphere((0.6, 0.6, 0.0), 0.2, name='still'),
                 Ellipsoid(center=(0.0, 0.9, 0.3), semi_axes=(0.1, 0.3, 0.15),
                           velocity=(0.2, -0.3, 0.0), name='moving'),
                 Ellipsoid.sphere((0.8, -0.2, 0.4), 0.12, velocity=(-0.4, 0.2, -0.1))]
    sims = [UR10Sim(mode=mode, q0=Q_WORK, bounded_contacts=bounded) for bounded in (True, False)]
    for sim in sims:
        sim.set_obstacles(obstacles)
    model, data = sims[0].model, sims[0].data
    robot = [g for g in range(model.ngeom) if model.geom_contype[g] == 1]
    slots = [model.geom(f'obstacle_{slot}').id for slot in range(len(obstacles))]
    kinds = set()
    target = Q_WORK
    for number in range(600):
        if number % 200 == 0:
            # The middle target folds the forearm onto the wrist (a self contact).
            target = SELF_CONTACT if number == 200 else Q_WORK + rng.uniform(-1.5, 1.5, 6)
        command = np.clip(10.0 * (target - sims[1].state()[1]), -4.0, 4.0)
        for sim in sims:
            sim.set_command(command)
            sim.step(TIMESTEP * (1 + number % 3))
        bounded, full = sims
        assert bounded.contact_pairs() == full.contact_pairs()
        assert bounded.contacts() == full.contacts()
        assert bounded.contact_steps == full.contact_steps
        expected = min(mujoco.mj_geomDistance(model, data, r, o, 100.0, None)
                       for r in robot for o in slots)
        assert bounded.clearance() == pytest.approx(expected, abs=1e-12)
        kinds |= {contact.kind for contact in full.contact_pairs()}
    for a, b in zip(sims[0].state(), sims[1].state()):
        np.testing.assert_array_equal(a, b)
    # Not vacuous: the run touched obstacles and the arm itself.
    assert {'obstacle', 'self'} <= kinds, kinds
    assert sims[1].contact_steps > 0
