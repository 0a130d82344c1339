"""The sim's three ground truths agree: clearance, contact count and named contacts (issue 13).

A wall-time scene (``bench/results/wall_scenes.md``, sweep_3_0011) reported -11.9 cm of
clearance with no contact state: the named report (``/sim/contacts``) came from
``mj_collision``, whose broad phase bounded an obstacle by the box of its compiled slot size,
so an obstacle larger than that was missed when only its outer part reached the arm.
"""

from hqp_controller.obstacles import Ellipsoid
import numpy as np
import pytest
from ur10_sim_bridge.sim import UR10Sim

Q_WORK = np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0])
# Deeper than this (m) every report must see the contact; the hulls' narrow phases agree to
# ~1e-6 m, so a tolerance keeps grazing placements out of the comparison.
DEEP = 1e-4


@pytest.mark.parametrize('mode', ['servo', 'kinematic'])
def test_a_large_obstacle_reaching_the_arm_with_its_rim_is_named(mode: str) -> None:
    """A sphere of r = 0.34 m whose rim overlaps the tool by 5 cm: every report sees it."""
    sim = UR10Sim(mode=mode, q0=Q_WORK)
    tool, _ = sim.tool0_pose()
    sim.set_obstacles([Ellipsoid.sphere(tool + np.array([0.0, 0.0, 0.29]), 0.34, name='big')])
    sim.step(sim.timestep)
    assert sim.clearance() < -0.05
    assert sim.contacts() > 0
    assert [c.other for c in sim.contact_pairs() if c.kind == 'obstacle'], sim.contact_pairs()


def test_clearance_count_and_names_agree_on_random_ellipsoids() -> None:
    """300 seeded ellipsoids of 5-35 cm semi-axes around the tool, rotated: the same verdict."""
    rng = np.random.default_rng(13)
    sim = UR10Sim(mode='servo', q0=Q_WORK)
    tool, _ = sim.tool0_pose()
    compared = touching = 0
    for _ in range(300):
        quaternion = rng.normal(size=4)
        x, y, z, w = quaternion / np.linalg.norm(quaternion)
        rotation = np.array([
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        obstacle = Ellipsoid(center=tool + rng.normal(scale=0.3, size=3),
                             semi_axes=rng.uniform(0.05, 0.35, size=3), rotation=rotation)
        sim.set_obstacles([obstacle])
        sim.step(sim.timestep)
        clearance = sim.clearance()
        if abs(clearance) < DEEP:
            continue
        compared += 1
        named = any(c.kind == 'obstacle' for c in sim.contact_pairs())
        assert (clearance < 0.0) == (sim.contacts() > 0) == named, (obstacle, clearance)
        touching += clearance < 0.0
    # Both verdicts occur often enough for the comparison to mean something.
    assert compared > 250 and 30 < touching < compared - 30
