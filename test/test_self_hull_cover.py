"""Every geom the sim collides between links is in ``self_avoidance``'s model, on every arm.

The sim's self contacts are on every collision geom of the arm (``ur10_sim_bridge.model``); the
self-avoidance rows were on the mesh hulls only, which missed the Panda's finger boxes: they stick
out of the hand's hull and touched link 1 in seed 62's Panda scene 12 while the rows saw 1.4 cm
(bench/results/sweep_robots.md). A geom is left out only when it lies inside a mesh hull of its
own link (``hqp_controller.hull_cover``).
"""

from hqp_controller.arm_spec import robot_bodies
from hqp_controller.hull_cover import covered_geoms
from hqp_controller.robot_description import load, SHIPPED
from hqp_controller.tasks.self_avoidance import SelfCollisionModel
import mujoco
import numpy as np
import pytest
from self_contacts import sim_self_contacts
from ur10_sim_bridge.model import build_detector_model

#: Seed 62's Panda scene 12, the sim's first self contact (panda_link1 / panda_link7, a finger
#: box), in-process with perfect perception.
PANDA_FOLD = np.array([-2.6253984814332285, -0.019057520252583275, 1.1230194932535977,
                       -2.8315949767073985, -0.11609588047660746, 1.0219741870298646,
                       -1.3646595408428948])


def _touching(model: SelfCollisionModel, q: np.ndarray) -> set:
    distances, _ = model.rows(q, 10.0)
    return {tuple(name.split('-')) for name, d in zip(model.pair_names, distances) if d <= 0.0}


@pytest.mark.parametrize('robot', sorted(SHIPPED))
def test_self_contacts_are_the_sims_on_every_arm(robot):
    """A pair touches in the model exactly when the sim reports it (random postures, seeded)."""
    description = load(robot)
    bodies = robot_bodies(description)
    model = SelfCollisionModel(description)
    detector = build_detector_model(description)
    data = mujoco.MjData(detector)
    rng = np.random.default_rng(1)
    lower, upper = np.asarray(description.q_min), np.asarray(description.q_max)
    contacts = 0
    for _ in range(150):
        q = rng.uniform(np.maximum(lower, -np.pi), np.minimum(upper, np.pi))
        reported = sim_self_contacts(detector, data, bodies, q)
        assert _touching(model, q) == reported, (robot, q.tolist())
        contacts += bool(reported)
    assert contacts > 10


def test_panda_finger_contact_is_seen():
    """Scene 12's posture: the sim's finger / link 1 contact is a touching pair of the rows."""
    description = load('panda')
    model = SelfCollisionModel(description)
    detector = build_detector_model(description)
    data = mujoco.MjData(detector)
    reported = sim_self_contacts(detector, data, robot_bodies(description), PANDA_FOLD)
    assert ('panda_link1', 'panda_link7') in reported
    assert _touching(model, PANDA_FOLD) == reported


def test_only_boxes_inside_a_hull_of_their_link_are_covered():
    """The UR10's ee_link box lies in the wrist 3 hull; the Panda's finger boxes do not all."""
    for robot, inside, outside in (('ur10', {'ee_link_collision_0'}, set()),
                                   ('panda', set(), {'panda_leftfinger_collision_0'})):
        model = SelfCollisionModel(load(robot))
        covered = {model.model.geom(g).name for g in covered_geoms(model.model, model.data)}
        assert inside <= covered
        assert not outside & covered
        used = set(model.pairs[:, :2].reshape(-1).tolist())
        assert not {model.model.geom(g).name for g in used} & covered
