"""Which collision geoms of an arm lie inside a mesh hull of their own body.

A geom wholly inside another convex geom of the same rigid body can be left out of a distance
check: whatever reaches it reaches the hull around it first. Everything else the simulation
collides must be checked, whatever its type: the Panda's finger boxes stick out of the hand's
mesh hull, and a check on the meshes alone missed them touching link 0 and link 1 (seed 62's
Panda scenes 12 and 19, bench/results/sweep_robots.md). The UR arms' 5 mm ``ee_link`` box lies
inside the wrist 3 hull.
"""

import itertools
from typing import Set, TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import mujoco

#: Distance, m, a corner may lie outside a hull and still count as inside (round-off of the
#: hull's facet planes).
TOLERANCE = 1e-9


def box_corners(model: 'mujoco.MjModel', data: 'mujoco.MjData', geom: int) -> np.ndarray:
    """Return the 8 corners (8, 3) of box ``geom`` in the world at ``data``'s kinematics, m."""
    signs = np.array(list(itertools.product((-1.0, 1.0), repeat=3)))
    local = signs * model.geom_size[geom]
    return data.geom_xpos[geom] + local @ data.geom_xmat[geom].reshape(3, 3).T


def inside_mesh(model: 'mujoco.MjModel', data: 'mujoco.MjData', mesh_geom: int,
                points: np.ndarray) -> bool:
    """Whether every point (k, 3) world, m, lies inside the convex hull of ``mesh_geom``'s mesh.

    MuJoCo stores a mesh's vertices in its geom's frame (recentred when compiled).
    """
    from scipy.spatial import ConvexHull
    mesh = model.geom_dataid[mesh_geom]
    start, count = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
    hull = ConvexHull(np.asarray(model.mesh_vert[start:start + count], dtype=float))
    rotation = data.geom_xmat[mesh_geom].reshape(3, 3)
    local = (np.asarray(points, dtype=float) - data.geom_xpos[mesh_geom]) @ rotation
    # Facet planes a x + b <= 0 inside (Qhull's outward normals).
    heights = local @ hull.equations[:, :3].T + hull.equations[:, 3]
    return bool(np.all(heights <= TOLERANCE))


def covered_geoms(model: 'mujoco.MjModel', data: 'mujoco.MjData') -> Set[int]:
    """Return the box geoms whose 8 corners lie inside one mesh hull of their own body.

    ``data`` must hold the kinematics of some configuration (``mj_kinematics``): a geom and
    the hulls of its own body keep their relative pose in every one. Geoms of other types are
    never covered (they are checked as they are).
    """
    import mujoco
    box, mesh = mujoco.mjtGeom.mjGEOM_BOX, mujoco.mjtGeom.mjGEOM_MESH
    covered = set()
    for geom in range(model.ngeom):
        if model.geom_type[geom] != box:
            continue
        corners = box_corners(model, data, geom)
        body = model.geom_bodyid[geom]
        if any(model.geom_type[other] == mesh and model.geom_bodyid[other] == body
               and inside_mesh(model, data, other, corners) for other in range(model.ngeom)):
            covered.add(geom)
    return covered
