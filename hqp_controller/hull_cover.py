"""Which collision geoms of an arm lie inside a mesh hull of their own body.

A geom wholly inside another convex geom of the same rigid body can be left out of a distance
check: whatever reaches it reaches the hull around it first. Everything else the simulation
collides must be checked, whatever its type: the Panda's finger boxes stick out of the hand's
mesh hull, and a check on the meshes alone missed them touching link 0 and link 1 (seed 62's
Panda scenes 12 and 19, bench/results/sweep_robots.md). The UR arms' 5 mm ``ee_link`` box lies
inside the wrist 3 hull.
"""

import itertools
from typing import Optional, Set, TYPE_CHECKING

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


def hull_planes(model: 'mujoco.MjModel', mesh: int) -> np.ndarray:
    """Return the facet planes (F, 4) of mesh ``mesh``'s convex hull: unit n (3,) and b, m.

    A point x of the mesh's frame (its geom's) is inside when n . x + b <= 0 for every facet.
    The facets are those of the hull MuJoCo compiled for the mesh (``mesh_graph``, built with
    Qhull when the model was compiled): the hull the sim collides and ``mj_geomDistance``
    measures, with no hull computed again here (which took scipy's import, 0.4-2.8 s of
    start-up; bench/results/startup.md). A mesh compiled without one (``mesh_graphadr`` -1)
    gets scipy's hull of its vertices.
    """
    start, count = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
    vertices = np.asarray(model.mesh_vert[start:start + count], dtype=float)
    address = int(model.mesh_graphadr[mesh])
    if address < 0:
        from scipy.spatial import ConvexHull
        return np.asarray(ConvexHull(vertices).equations, dtype=float)
    # mesh_graph: numvert, numface, vert_edgeadr (numvert), vert_globalid (numvert),
    # edge_localid (numvert + 3 numface), face_globalid (3 numface, mesh vertex ids).
    graph = model.mesh_graph[address:]
    hull_vertices, faces = int(graph[0]), int(graph[1])
    first = 2 + 3 * hull_vertices + 3 * faces
    corners = vertices[np.asarray(graph[first:first + 3 * faces]).reshape(faces, 3)]
    # Outward by the facets' winding (counter-clockwise seen from outside).
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    lengths = np.linalg.norm(normals, axis=1)
    keep = lengths > 0.0
    normals = normals[keep] / lengths[keep, None]
    # Each plane through the hull's farthest vertex along its normal, not through its own
    # corners: a sliver facet's normal is round-off (1e-12 m^2 facets on the UR5's upper arm),
    # and a plane through its corners would cut the hull by centimetres. A supporting plane never
    # cuts it, whatever its normal; the facets' own normals make it the hull.
    hull = vertices[np.asarray(graph[2 + hull_vertices:2 + 2 * hull_vertices])]
    offsets = -np.max(normals @ hull.T, axis=1)
    return np.column_stack((normals, offsets))


def inside_mesh(model: 'mujoco.MjModel', data: 'mujoco.MjData', mesh_geom: int,
                points: np.ndarray, planes: Optional[np.ndarray] = None) -> bool:
    """Whether every point (k, 3) world, m, lies inside the convex hull of ``mesh_geom``'s mesh.

    MuJoCo stores a mesh's vertices in its geom's frame (recentred when compiled).
    ``planes``: the mesh's ``hull_planes`` when already computed.
    """
    if planes is None:
        planes = hull_planes(model, model.geom_dataid[mesh_geom])
    rotation = data.geom_xmat[mesh_geom].reshape(3, 3)
    local = (np.asarray(points, dtype=float) - data.geom_xpos[mesh_geom]) @ rotation
    heights = local @ planes[:, :3].T + planes[:, 3]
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
