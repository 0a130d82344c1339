"""The sim's self contacts at a posture, read from MuJoCo's own contact check."""

import mujoco
import numpy as np


def sim_self_contacts(detector: mujoco.MjModel, data: mujoco.MjData, bodies: list[str],
                      q: np.ndarray) -> set[tuple[str, str]]:
    """Body pairs the sim's contact check reports as self contacts at ``q``.

    Args:
        detector: The sim's contact model (``ur10_sim_bridge.model.build_detector_model``).
        data: Its data, overwritten.
        bodies: The arm's bodies in chain order; a pair is ordered by it.
        q: Joint positions, shape (n,), rad.
    """
    data.qpos[:] = q
    mujoco.mj_kinematics(detector, data)
    mujoco.mj_collision(detector, data)
    found = set()
    for first, second in data.contact.geom[:data.ncon].tolist():
        a = detector.body(detector.geom_bodyid[first]).name
        b = detector.body(detector.geom_bodyid[second]).name
        if a in bodies and b in bodies:
            found.add(tuple(sorted((a, b), key=bodies.index)))
    return found
