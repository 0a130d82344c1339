"""``hull_cover.hull_planes``: the facets of the hull MuJoCo compiled, without scipy.

The self-avoidance model's covered boxes were found with scipy's ``ConvexHull`` of each mesh,
which imported ``scipy.spatial`` at the controller node's start (0.4-2.8 s of its start-up,
bench/results/startup.md). MuJoCo already holds each collision mesh's hull (``mesh_graph``):
its facet planes must bound the same solid as the hull of the mesh's vertices.
"""

import os
import subprocess
import sys

from hqp_controller.hull_cover import hull_planes
from hqp_controller.robot_description import load, SHIPPED
from hqp_controller.tasks.self_avoidance import _robot_model
import numpy as np
import pytest
from scipy.spatial import ConvexHull

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.mark.parametrize('robot', sorted(SHIPPED))
def test_planes_bound_the_vertices_hull(robot):
    """Every mesh: unit outward normals, vertices inside, points clear of it sorted as scipy's."""
    model = _robot_model(load(robot))
    rng = np.random.default_rng(3)
    for mesh in range(model.nmesh):
        start, count = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
        vertices = np.asarray(model.mesh_vert[start:start + count], dtype=float)
        planes = hull_planes(model, mesh)
        np.testing.assert_allclose(np.linalg.norm(planes[:, :3], axis=1), 1.0, atol=1e-12)
        # MuJoCo's Qhull merges vertices within round-off (a few nm out on the UR3 and UR5).
        assert np.all(vertices @ planes[:, :3].T + planes[:, 3] <= 1e-8)
        reference = ConvexHull(vertices).equations
        low, high = vertices.min(axis=0), vertices.max(axis=0)
        points = rng.uniform(low - 0.2 * (high - low), high + 0.2 * (high - low), (2000, 3))
        scipy_height = np.max(points @ reference[:, :3].T + reference[:, 3], axis=1)
        height = np.max(points @ planes[:, :3].T + planes[:, 3], axis=1)
        # Away from the surface (both hulls' vertices agree to round-off) the verdicts agree.
        clear = np.abs(scipy_height) > 1e-4
        assert clear.sum() > 1500
        np.testing.assert_array_equal(height[clear] <= 0.0, scipy_height[clear] <= 0.0)


def test_covered_geoms_import_no_scipy_spatial():
    """Building the UR10's self-collision model (covered boxes included) leaves scipy out."""
    code = ('import sys\n'
            'from hqp_controller.tasks.self_avoidance import SelfCollisionModel\n'
            'model = SelfCollisionModel()\n'
            "assert model.model.geom('ee_link_collision_0').id not in "
            'set(model.pairs[:, :2].reshape(-1).tolist())\n'
            "sys.exit(3 if 'scipy.spatial' in sys.modules else 0)\n")
    done = subprocess.run([sys.executable, '-c', code], cwd=ROOT, capture_output=True,
                          env=dict(os.environ, PYTHONPATH=ROOT), timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
