"""Every shipped arm: facts from its URDF, capsules holding its meshes, kinematics, simulation."""

import os

from hqp_controller.arm_spec import robot_bodies
from hqp_controller.capsules import (capsule_gap, fit_capsule, fitted_segments, HOUSING_SPACING,
                                     LinkSegment, refined_triangles, segment_distances)
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.robot import RobotModel
from hqp_controller.robot_description import DEFAULT_ACCELERATION_LIMIT, from_urdf, load
from hqp_controller.shipped_robots import SHIPPED, UR10_SEGMENTS
from hqp_controller.urdf import link_triangles, read_stl
import mujoco
import numpy as np
import pinocchio as pin
import pytest
from ur10_sim_bridge.sim import UR10Sim

ROBOTS = sorted(SHIPPED)
LINKS = [(name, link) for name in ROBOTS
         for link in dict.fromkeys(segment.frame for segment in load(name).segments)]


def _held(points: np.ndarray, segment: LinkSegment) -> np.ndarray:
    """(P,) whether each of the (P, 3) points (m) lies inside the capsule."""
    return segment_distances(points, np.array(segment.start), np.array(segment.end)) \
        <= segment.radius


def _configurations(model: RobotModel, count: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    low = np.maximum(model.q_min, -np.pi)
    high = np.minimum(model.q_max, np.pi)
    return rng.uniform(low, high, size=(count, model.dof))


@pytest.fixture(scope='module', params=ROBOTS)
def model(request: pytest.FixtureRequest) -> RobotModel:
    return RobotModel(request.param)


def test_shipped_robots_take_their_joints_and_limits_from_the_urdf() -> None:
    panda = load('panda')
    assert panda.dof == 7 and panda.joint_names[0] == 'panda_joint1'
    assert panda.tool_frame == 'panda_hand_tcp' and panda.base_frame == 'panda_link0'
    assert panda.q_min[3] == -3.0718 and panda.q_max[3] == -0.0698
    assert panda.qd_max == (2.175,) * 4 + (2.61,) * 3
    ur5 = load('ur5')
    assert ur5.joint_names == load('ur10').joint_names and ur5.base_frame == 'base_link'
    # The UR10 and the UR5 keep the real CB3's speeds, not the URDF's (3.15 / 3.2 on the UR5).
    assert ur5.qd_max == (3.1416,) * 6
    assert load().qd_max == (2.094, 2.094, 3.1416, 3.1416, 3.1416, 3.1416)
    assert load().segments == UR10_SEGMENTS
    # Only the Panda publishes acceleration limits (libfranka's kMaxJointAcceleration).
    assert panda.qdd_max == (15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0)
    for name in ROBOTS:
        description = load(name)
        if name != 'panda':
            assert description.qdd_max == (DEFAULT_ACCELERATION_LIMIT,) * description.dof
        assert np.all(np.array(description.q_min) <= description.initial)
        assert np.all(np.array(description.initial) <= description.q_max)


def test_overrides_and_bad_input_are_checked() -> None:
    description = load('panda', qd_max=1.0, qdd_max=[2.0] * 7)
    assert description.qd_max == (1.0,) * 7 and description.qdd_max == (2.0,) * 7
    with pytest.raises(ValueError, match='7 finite numbers'):
        load('panda', qd_max=[1.0] * 6)
    with pytest.raises(ValueError, match='q_min must be below q_max'):
        load('ur5', q_min=[1.0] * 6, q_max=[0.0] * 6)
    with pytest.raises(ValueError, match='unknown robot'):
        load('kuka')
    with pytest.raises(ValueError, match='tool_frame'):
        load(load('ur5').urdf_path)
    with pytest.raises(ValueError, match='no link'):
        load('ur5', tool_frame='no_such_link')
    with pytest.raises(ValueError, match='7 finite joint positions'):
        RobotModel('panda').forward(np.zeros(6))


def test_a_urdf_path_gives_the_shipped_description() -> None:
    shipped = load('ur5')
    by_path = load(shipped.urdf_path, tool_frame='tool0')
    assert by_path.joint_names == shipped.joint_names
    # A path gets one fitted capsule per link; the shipped UR5's upper arm has three.
    assert by_path.segments[1:] == shipped.segments[3:]
    assert by_path.segments[0].frame == 'upper_arm_link'
    assert by_path.q_min == shipped.q_min
    assert by_path.qd_max == (3.15, 3.15, 3.15, 3.2, 3.2, 3.2)


def test_another_tool_frame_is_controlled() -> None:
    flange = RobotModel(load('panda', tool_frame='panda_link8'))
    tcp = RobotModel('panda')
    q = np.array(tcp.description.rest)
    # The TCP is 0.1034 m beyond the flange, along the flange's z axis.
    flange_kin, tcp_kin = flange.forward(q), tcp.forward(q)
    offset = tcp_kin.tool_position - flange_kin.tool_position
    np.testing.assert_allclose(offset, 0.1034 * flange_kin.tool_rotation[:, 2], atol=1e-9)


@pytest.mark.parametrize('robot, link', LINKS)
def test_every_collision_vertex_lies_inside_its_capsule(robot: str, link: str) -> None:
    """Conservative capsules: the whole collision surface inside, a link's one capsule tight.

    The surface is cut into cells of at most 2 cm (each convex): every cell has its three
    corners inside one capsule of its link, so it lies wholly inside it. A link with several
    capsules (the UR5's and UR3's upper arms) needs each of them.
    """
    description = load(robot)
    segments = [segment for segment in description.segments if segment.frame == link]
    triangles = link_triangles(description.urdf_text(), description.urdf_path, link,
                               robot_bodies(description))
    cells = refined_triangles(triangles, HOUSING_SPACING)
    held = np.array([_held(cells.reshape(-1, 3), s).reshape(-1, 3).all(axis=1)
                     for s in segments])
    assert held.any(axis=0).all()
    for index in range(len(segments)):
        assert not np.delete(held, index, axis=0).any(axis=0).all(), segments[index].name
    if len(segments) == 1:
        gap = capsule_gap(triangles.reshape(-1, 3), segments[0])
        assert segments[0].radius - 0.002 < gap <= segments[0].radius


@pytest.mark.parametrize('robot', ['ur5', 'ur3'])
def test_the_ur5_and_ur3_upper_arms_are_fitted_to_their_housings(robot: str) -> None:
    """The written capsules are what ``fit_housing`` gives, and tighter than one capsule.

    Three: on the shoulder-lift axis round its housing, on the elbow axis round the other, and
    one round the tube, each thinner than the one capsule round the whole link.
    """
    description = load(robot)
    text, path, bodies = description.urdf_text(), description.urdf_path, \
        robot_bodies(description)
    fitted = fitted_segments(text, path, ['upper_arm_link'], bodies, housings=['upper_arm_link'])
    shipped = [s for s in description.segments if s.frame == 'upper_arm_link']
    assert [s.name for s in shipped] == ['upper_arm_housing', 'upper_arm_housing_2', 'upper_arm']
    assert [s.name for s in fitted] == [s.name for s in shipped]
    for mine, theirs in zip(shipped, fitted):
        assert mine.radius == theirs.radius
        np.testing.assert_allclose(mine.start, theirs.start, atol=1e-4)
        np.testing.assert_allclose(mine.end, theirs.end, atol=1e-4)
    single = fitted_segments(text, path, ['upper_arm_link'], bodies)[0]
    assert max(s.radius for s in shipped) < single.radius - 0.01
    # The housings lie on the joint axes (y of the link frame) through the joint origins.
    for housing in shipped[:2]:
        assert housing.start[0] == housing.end[0] == 0.0
        assert housing.start[2] == housing.end[2]


@pytest.mark.parametrize('robot', ROBOTS)
def test_every_body_the_sim_collides_lies_inside_one_capsule(robot: str) -> None:
    """Each collision geom of a capsule-covered body, as MuJoCo compiles it, is in one capsule.

    MuJoCo collides a mesh's convex hull: with every compiled vertex inside one (convex)
    capsule, the hull is too. A link with several capsules collides as the pieces they hold.
    """
    description = load(robot)
    model = UR10Sim(mode='kinematic', robot=description).model
    # A link welded into another's body (the Panda's hand) is a site of that body.
    by_body: dict = {}
    for segment in description.segments:
        site = model.site(segment.frame)
        rotation = np.zeros(9)
        mujoco.mju_quat2Mat(rotation, model.site_quat[site.id])
        rotation, offset = rotation.reshape(3, 3), model.site_pos[site.id]
        by_body.setdefault(int(model.site_bodyid[site.id]), []).append(LinkSegment(
            segment.name, segment.frame, tuple(rotation @ segment.start + offset),
            tuple(rotation @ segment.end + offset), segment.radius))
    for body, segments in by_body.items():
        geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] == body]
        frames = {segment.frame for segment in segments}
        assert len(geoms) >= max(len([s for s in segments if s.frame == f]) for f in frames)
        for geom in geoms:
            if model.geom_type[geom] == mujoco.mjtGeom.mjGEOM_MESH:
                mesh = model.geom_dataid[geom]
                start = model.mesh_vertadr[mesh]
                local = model.mesh_vert[start:start + model.mesh_vertnum[mesh]]
            else:
                size = model.geom_size[geom]
                local = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1)
                                  for z in (-1, 1)]) * size
            rotation = np.zeros(9)
            mujoco.mju_quat2Mat(rotation, model.geom_quat[geom])
            points = local @ rotation.reshape(3, 3).T + model.geom_pos[geom]
            assert any(_held(points, s).all() for s in segments), model.geom(geom).name


def test_the_ur10_capsules_hold_the_raw_collision_meshes() -> None:
    """The check of the hand-made UR10 capsules on the STL files themselves (meshes/ur10)."""
    root = os.path.dirname(os.path.dirname(load().urdf_path))
    meshes = {'upper_arm': 'upperarm', 'forearm': 'forearm', 'wrist_1': 'wrist1',
              'wrist_2': 'wrist2', 'wrist_3': 'wrist3'}
    for segment in UR10_SEGMENTS:
        vertices = read_stl(os.path.join(root, 'meshes', 'ur10', 'collision',
                                         meshes[segment.name] + '.stl'))
        assert segment.radius - 0.002 < capsule_gap(vertices, segment) <= segment.radius


@pytest.mark.parametrize('seed', range(5))
def test_fitted_capsules_hold_random_clouds_and_beat_the_bounding_sphere(seed: int) -> None:
    rng = np.random.default_rng(seed)
    points = rng.normal(size=(400, 3)) * rng.uniform(0.02, 0.3, size=3) + rng.normal(size=3)
    rotation, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    points = points @ rotation.T
    start, end, radius = fit_capsule(points)
    segment = LinkSegment('cloud', 'link', tuple(start), tuple(end), radius)
    assert capsule_gap(points, segment) <= radius + 1e-12
    length = float(np.linalg.norm(end - start))
    volume = np.pi * radius ** 2 * length + 4.0 / 3.0 * np.pi * radius ** 3
    sphere = np.max(np.linalg.norm(points - 0.5 * (points.min(0) + points.max(0)), axis=1))
    assert volume <= 4.0 / 3.0 * np.pi * sphere ** 3


def test_kinematics_match_pinocchio(model: RobotModel) -> None:
    """Tool and capsule end points and their linear Jacobians against Pinocchio's frames."""
    frames = [model.model.getFrameId(segment.frame) for segment in model.segments]
    tool = model.model.getFrameId(model.description.tool_frame)
    for q in _configurations(model, 5, seed=11):
        kin = model.forward(q)
        pin.computeJointJacobians(model.model, model.data, q)
        pin.updateFramePlacements(model.model, model.data)
        world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        np.testing.assert_allclose(kin.tool_position, model.data.oMf[tool].translation,
                                   atol=1e-12)
        np.testing.assert_allclose(kin.tool_rotation, model.data.oMf[tool].rotation, atol=1e-12)
        jacobian = pin.getFrameJacobian(model.model, model.data, tool, world)
        np.testing.assert_allclose(kin.tool_jacobian, jacobian[:3], atol=1e-12)
        for index, (segment, frame) in enumerate(zip(model.segments, frames)):
            placement = model.data.oMf[frame]
            jacobian = pin.getFrameJacobian(model.model, model.data, frame, world)
            for local, point, point_jacobian in (
                    (segment.start, kin.segment_starts[index], kin.start_jacobians[index]),
                    (segment.end, kin.segment_ends[index], kin.end_jacobians[index])):
                expected = placement.act(np.array(local, dtype=float))
                np.testing.assert_allclose(point, expected, atol=1e-12)
                # v_p = v_frame + w x (p - o_frame)
                lever = expected - placement.translation
                skew = np.array([[0.0, -lever[2], lever[1]], [lever[2], 0.0, -lever[0]],
                                 [-lever[1], lever[0], 0.0]])
                np.testing.assert_allclose(point_jacobian, jacobian[:3] - skew @ jacobian[3:],
                                           atol=1e-12)


@pytest.mark.parametrize('robot', ROBOTS)
def test_the_sim_of_each_robot_steps_and_reports_clearance(robot: str) -> None:
    description = load(robot)
    model = RobotModel(description)
    sim = UR10Sim(mode='servo', q0=description.initial, robot=description)
    assert sim.joint_names == description.joint_names
    position, _ = sim.tool0_pose()
    np.testing.assert_allclose(position, model.tool_position(description.initial), atol=1e-9)
    # Beyond the tool, away from the base axis: clear of the arm.
    outward = np.array([position[0], position[1], 0.0])
    center = position + 0.35 * outward / np.linalg.norm(outward)
    sim.set_obstacles([Ellipsoid(center, np.full(3, 0.1))])
    command = np.full(description.dof, 0.2)
    sim.set_command(command)
    sim.step(0.2)
    _, q, qdot = sim.state()
    np.testing.assert_allclose(qdot, command, atol=1e-3)
    assert np.all(q > np.asarray(description.initial))
    position, _ = sim.tool0_pose()
    np.testing.assert_allclose(position, model.tool_position(q), atol=1e-9)
    # The ground truth: the nearest robot geom is no farther than the tool frame.
    clearance = sim.clearance()
    assert 0.0 < clearance <= np.linalg.norm(position - center) - 0.1 + 1e-9
    assert sim.contact_pairs() == []


@pytest.mark.parametrize('robot', ROBOTS)
def test_no_self_contact_at_the_start_posture(robot: str) -> None:
    """The detector reports no self contact where the sim starts by default."""
    description = load(robot)
    sim = UR10Sim(mode='kinematic', q0=description.initial, robot=description)
    sim.step(sim.timestep)
    assert sim.contact_pairs() == []


def test_a_urdf_path_without_shipping_data_is_described(tmp_path: str) -> None:
    """A URDF copied elsewhere keeps working: package:// meshes resolve into example-robot-data."""
    shipped = load('ur3')
    copy = os.path.join(str(tmp_path), 'ur3.urdf')
    with open(copy, 'w', encoding='utf-8') as stream:
        stream.write(shipped.urdf_text())
    description = from_urdf(copy, 'tool0', name='copy')
    assert description.segments[0].frame == 'upper_arm_link'
    # Fitted alone, the upper arm gets one capsule; the shipped UR3 three (its housings).
    assert [s.frame for s in description.segments] == list(dict.fromkeys(
        s.frame for s in shipped.segments))
    assert description.segments[1:] == shipped.segments[3:]
    assert description.segments[0].radius > max(s.radius for s in shipped.segments[:3])


@pytest.mark.parametrize('robot', ['panda', 'ur5'])
def test_closed_loop_in_direct_mode_reaches_the_goal(robot: str) -> None:
    """``robot:`` in a scenario switches every node: the arm reaches a goal past an obstacle."""
    from hqp_dmp.run import run
    from hqp_dmp.scenario import Scenario
    description = load(robot)
    start = RobotModel(description).tool_position(description.initial)
    goal = start + np.array([0.1, 0.15, -0.15])
    scenario = Scenario.from_dict({
        'robot': robot, 'duration': 4.0, 'mode': 'attractor', 'stack': 'table_4_4_smooth',
        'goals': [{'t': 0.1, 'position': goal.tolist()}],
        'obstacles': [{'name': 'aside', 'center': (start + [0.0, -0.35, 0.0]).tolist(),
                       'radius': 0.05}]}, robot)
    summary = run(scenario, record=False, direct=True)
    assert not summary['stalled'] and summary['command_count'] == 398
    assert all(len(command) == description.dof for _, command in summary['commands'])
    assert len(summary['max_qd_ratio']) == description.dof
    assert summary['goal_error_m'] < 0.01
    assert summary['contact_steps'] == 0 and summary['safe_exits'] == 0
    assert 0.05 < summary['min_clearance_m'] < 1.0


def test_sweep_scenes_are_drawn_for_another_arm() -> None:
    """``hqp-dmp sweep --robot panda``: 7-joint starts within the limits, the robot in the file."""
    from hqp_dmp import scenes
    from hqp_dmp.scenario import Scenario
    workspace = scenes.Workspace('panda')
    geometry = workspace.geometry
    assert geometry.elbow is None and geometry.shoulder[2] == pytest.approx(0.333)
    assert geometry.goal_tool_radius == load('panda').segments[-1].radius
    scene = scenes.generate_scene(3, 0, workspace=workspace)
    assert scene == scenes.generate(1, 3, robot='panda')[0]
    assert len(scene.initial_q) == 7 and scene.robot == 'panda'
    panda = load('panda')
    assert np.all(np.array(panda.q_min) <= scene.initial_q)
    assert np.all(np.array(scene.initial_q) <= panda.q_max)
    tool = RobotModel(panda).tool_position(scene.goal_q)
    np.testing.assert_allclose(tool, scene.goal, atol=1e-4)
    reach = np.linalg.norm(tool - geometry.shoulder)
    assert geometry.reach_range[0] <= reach <= geometry.reach_range[1]
    scenario = Scenario.from_dict(scene.to_scenario_dict())
    assert scenario.robot == 'panda'
    assert scenario.parameters['sim_bridge']['initial_q'] == list(scene.initial_q)
    assert scenes.classify(scene, workspace).start_clearance >= scenes.CLEARANCE
    # The UR10's scenes are those drawn before: its geometry is the module's constants.
    ur10 = scenes.arm_geometry()
    assert (ur10.reach_range, ur10.column_radius) == (scenes.REACH_RANGE, scenes.COLUMN_RADIUS)
    assert 'robot' not in scenes.generate(1, 3)[0].to_scenario_dict()


def test_a_scenario_robot_key_reaches_every_node_and_sizes_initial_q() -> None:
    from hqp_dmp.scenario import Scenario, ScenarioError
    scenario = Scenario.from_dict({'robot': 'panda', 'duration': 1.0,
                                   'initial_q': list(load('panda').initial)})
    assert scenario.robot == 'panda'
    assert all(scenario.parameters[node]['robot'] == 'panda'
               for node in ('controller', 'dmp_generator', 'sim_bridge'))
    with pytest.raises(ScenarioError, match='initial_q'):
        Scenario.from_dict({'robot': 'panda', 'duration': 1.0, 'initial_q': [0.0] * 6})
    with pytest.raises(ScenarioError, match='robot'):
        Scenario.from_dict({'robot': 'kuka', 'duration': 1.0})
    assert Scenario.from_dict({'duration': 1.0}).robot == 'ur10'


def test_a_panda_recording_is_reported_with_its_seven_joints(tmp_path: str) -> None:
    """``hqp-dmp report --robot panda``: the Panda's joints, limits and goal error."""
    from hqp_dmp.recorded_run import load_run
    from hqp_dmp.run_metrics import compute_metrics
    from hqp_dmp.run import run
    from hqp_dmp.scenario import Scenario
    description = load('panda')
    start = RobotModel(description).tool_position(description.initial)
    scenario = Scenario.from_dict({
        'robot': 'panda', 'duration': 1.0, 'mode': 'attractor',
        'goals': [{'t': 0.1, 'position': (start + [0.1, 0.0, -0.1]).tolist()}]}, 'panda_report')
    out = os.path.join(str(tmp_path), 'run')
    summary = run(scenario, out_dir=out, record=True, direct=True)
    recorded = load_run(out, 'panda')
    metrics = compute_metrics(recorded)
    assert metrics['joint_names'] == list(description.joint_names)
    assert metrics['joint_samples'] > 50 and len(metrics['max_velocity_ratio']) == 7
    assert max(metrics['max_velocity_ratio']) > 0.01
    assert metrics['goal_error_m'] == pytest.approx(summary['goal_error_m'], abs=1e-9)
    # Read as a UR10's, no joint state of the recording has its joints.
    assert len(load_run(out).q) == 0
