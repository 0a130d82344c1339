"""The launch file names only executables and configuration files the package installs.

The file is read as Python source everywhere. Where ``launch`` and ``launch_ros`` import (a full
ROS 2 install with hqp_dmp in the ament index), its description is also run to the point of
node actions: which nodes start, with which executables and parameters. PyPI has no wheels of
``launch`` or ``launch_ros`` (rclpy's ``ros-jazzy-*`` wheels come without them), so in ``.venv``
that part is skipped and says why.
"""

import ast
import importlib.util
import os

from conftest import ROOT
from console_scripts import console_scripts
import pytest
import yaml

LAUNCH = os.path.join(ROOT, 'launch', 'sim.launch.py')
#: Packages other than hqp_dmp whose nodes the launch file may start.
OPTIONAL_PACKAGES = {'robot_state_publisher': 'robot_state_publisher'}
NO_LAUNCH = ('launch / launch_ros are not importable: PyPI has no ros-jazzy-launch or '
             'ros-jazzy-launch-ros wheels, so .venv has only the rclpy wheels; the launch file is '
             'checked as source by the other tests of this module')


def _launched_nodes() -> list[dict[str, object]]:
    tree = ast.parse(open(LAUNCH, encoding='utf-8').read())
    nodes = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, 'id', None) == 'Node':
            nodes.append({k.arg: k.value for k in node.keywords})
    return nodes


def _config_files() -> list[str]:
    """Names of the files joined under the package's config directory."""
    tree = ast.parse(open(LAUNCH, encoding='utf-8').read())
    return [node.value for node in ast.walk(tree)
            if isinstance(node, ast.Constant) and isinstance(node.value, str)
            and node.value.endswith(('.yaml', '.yml'))]


def test_launch_file_parses_and_defines_generate_launch_description() -> None:
    tree = ast.parse(open(LAUNCH, encoding='utf-8').read())
    names = [n.name for n in tree.body if isinstance(n, ast.FunctionDef)]
    assert 'generate_launch_description' in names


def test_launched_executables_are_console_scripts_that_import() -> None:
    scripts = console_scripts()
    nodes = _launched_nodes()
    assert len(nodes) >= 3
    executables = set()
    for node in nodes:
        package = ast.literal_eval(node['package'])
        executable = ast.literal_eval(node['executable'])
        if package != 'hqp_dmp':
            assert OPTIONAL_PACKAGES.get(package) == executable, f'{package} {executable}'
            continue
        assert executable in scripts, f'{executable} is not a console script of setup.py'
        executables.add(executable)
    assert {'controller', 'dmp_generator', 'sim_bridge'} <= executables
    for executable in executables:
        module, function = scripts[executable].split(':')
        path = os.path.join(ROOT, *module.split('.')) + '.py'
        assert os.path.exists(path), f'{executable} -> {module} has no source file'
        tree = ast.parse(open(path, encoding='utf-8').read())
        assert function in [n.name for n in tree.body if isinstance(n, ast.FunctionDef)]


@pytest.mark.parametrize('name', ['controller', 'dmp_generator', 'sim_bridge'])
def test_each_node_has_its_config_file_with_its_section(name: str) -> None:
    assert f'{name}.yaml' in _config_files()
    path = os.path.join(ROOT, 'config', f'{name}.yaml')
    data = yaml.safe_load(open(path, encoding='utf-8'))
    assert isinstance(data[name]['ros__parameters'], dict)
    launched = {ast.literal_eval(n['executable']): ast.literal_eval(n['name'])
                for n in _launched_nodes()}
    assert launched[name] == name, 'the node name must match the config section'


def test_every_named_config_file_exists() -> None:
    names = _config_files()
    assert names
    for name in names:
        assert os.path.exists(os.path.join(ROOT, 'config', name)), name


def test_robot_state_publisher_gets_the_bridge_urdf_only_where_it_exists() -> None:
    """The node is added behind an ament index look-up, on the URDF of ``urdf_text``."""
    source = open(LAUNCH, encoding='utf-8').read()
    tree = ast.parse(source)
    function = next(n for n in tree.body
                    if isinstance(n, ast.FunctionDef) and n.name == 'robot_state_publisher')
    guard = next(n for n in ast.walk(function) if isinstance(n, ast.Try))
    looked_up = [ast.literal_eval(c.args[0]) for c in ast.walk(guard)
                 if isinstance(c, ast.Call) and getattr(c.func, 'id', None)
                 == 'get_package_share_directory']
    assert looked_up == ['robot_state_publisher']
    assert [h.type.id for h in guard.handlers] == ['PackageNotFoundError']
    assert any(isinstance(n, ast.Return) and isinstance(n.value, ast.List) and not n.value.elts
               for n in ast.walk(guard)), 'no package: no node'
    imports = [(n.module, a.name) for n in ast.walk(function) if isinstance(n, ast.ImportFrom)
               for a in n.names]
    assert ('ur10_sim_bridge.model', 'urdf_text') in imports
    node = next(n for n in _launched_nodes()
                if ast.literal_eval(n['package']) == 'robot_state_publisher')
    keys = [k.value for d in ast.walk(node['parameters']) if isinstance(d, ast.Dict)
            for k in d.keys if isinstance(k, ast.Constant)]
    assert 'robot_description' in keys
    remapped = ast.literal_eval(node['remappings'])
    assert remapped == [('robot_description', '~/robot_description')], \
        'the sim bridge must stay the one publisher of /robot_description'
    # Added when the launch runs (OpaqueFunction), so that it reads the robot argument.
    body = next(n for n in tree.body
                if isinstance(n, ast.FunctionDef) and n.name == 'generate_launch_description')
    deferred = [k.value.id for n in ast.walk(body)
                if isinstance(n, ast.Call) and getattr(n.func, 'id', None) == 'OpaqueFunction'
                for k in n.keywords if k.arg == 'function']
    assert deferred == ['robot_state_publisher']
    assert [n.arg for n in function.args.args][0] == 'context'
    performed = [c for c in ast.walk(function) if isinstance(c, ast.Call)
                 and getattr(c.func, 'attr', None) == 'perform'
                 and _is_launch_configuration(c.func.value, 'robot')]
    assert performed, "robot_state_publisher must read the 'robot' argument"
    urdf_call = next(c for c in ast.walk(function) if isinstance(c, ast.Call)
                     and getattr(c.func, 'id', None) == 'urdf_text')
    assert 'description' in [k.arg for k in urdf_call.keywords], \
        "the published URDF must be the chosen robot's, not the default's"


def _is_launch_configuration(node: ast.AST, name: str) -> bool:
    """Whether ``node`` is ``LaunchConfiguration('<name>')``."""
    return (isinstance(node, ast.Call) and getattr(node.func, 'id', None) == 'LaunchConfiguration'
            and len(node.args) == 1 and isinstance(node.args[0], ast.Constant)
            and node.args[0].value == name)


def _bound_to_launch_configuration(body: ast.FunctionDef, name: str) -> set:
    """Local names assigned ``ParameterValue(LaunchConfiguration('<name>'), ...)`` in ``body``."""
    names = set()
    for node in ast.walk(body):
        if (isinstance(node, ast.Assign) and isinstance(node.value, ast.Call)
                and getattr(node.value.func, 'id', None) == 'ParameterValue'
                and node.value.args and _is_launch_configuration(node.value.args[0], name)):
            names.update(t.id for t in node.targets if isinstance(t, ast.Name))
    return names


def test_the_robot_argument_is_declared_and_reaches_every_node() -> None:
    """``robot:=panda``: declared with the UR10 default, and a parameter of each hqp_dmp node.

    Checked on the syntax tree: the argument's ``DeclareLaunchArgument``, then in each node's
    ``parameters`` a dictionary whose ``'robot'`` is that argument's value (the name bound to
    ``ParameterValue(LaunchConfiguration('robot'))``, or the configuration itself).
    """
    tree = ast.parse(open(LAUNCH, encoding='utf-8').read())
    body = next(n for n in tree.body
                if isinstance(n, ast.FunctionDef) and n.name == 'generate_launch_description')
    declared = {ast.literal_eval(n.args[0]): {k.arg: k.value for k in n.keywords}
                for n in ast.walk(body) if isinstance(n, ast.Call)
                and getattr(n.func, 'id', None) == 'DeclareLaunchArgument'}
    assert 'robot' in declared
    assert ast.literal_eval(declared['robot']['default_value']) == 'ur10'
    assert 'panda' in ast.literal_eval(declared['robot']['description'])
    bound = _bound_to_launch_configuration(body, 'robot')
    assert bound
    given = {}
    for node in _launched_nodes():
        if ast.literal_eval(node['package']) != 'hqp_dmp':
            continue
        values = [value for d in ast.walk(node['parameters']) if isinstance(d, ast.Dict)
                  for key, value in zip(d.keys, d.values)
                  if isinstance(key, ast.Constant) and key.value == 'robot']
        given[ast.literal_eval(node['name'])] = [
            (isinstance(v, ast.Name) and v.id in bound) or _is_launch_configuration(v, 'robot')
            for v in values]
    for name in ('sim_bridge', 'controller', 'dmp_generator', 'recorder'):
        assert given.get(name) == [True], f'{name}: robot parameter {given.get(name)}'


def test_the_bridge_config_selects_a_known_description_uri_style() -> None:
    """The launch file feeds robot_state_publisher by the bridge's ``description_uris``."""
    from ur10_sim_bridge.model import urdf_text
    path = os.path.join(ROOT, 'config', 'sim_bridge.yaml')
    uris = yaml.safe_load(open(path, encoding='utf-8'))['sim_bridge']['ros__parameters'][
        'description_uris']
    assert uris in ('package', 'file')
    text = urdf_text(resolve_packages=uris == 'file')
    assert text.lstrip().startswith('<?xml') or '<robot' in text
    assert ('package://' in text) == (uris == 'package')


def _launch_modules() -> tuple:
    """Import launch and launch_ros, or skip saying why they cannot be."""
    try:
        import launch
        import launch_ros.actions
        import launch_ros.utilities
    except ImportError:
        pytest.skip(NO_LAUNCH)
    from ament_index_python.packages import get_package_share_directory
    from ament_index_python.packages import PackageNotFoundError
    try:
        get_package_share_directory('hqp_dmp')
    except (PackageNotFoundError, EnvironmentError):
        pytest.skip('hqp_dmp is not in the ament index: source a colcon install of it first')
    return launch, launch_ros


def _described_nodes(arguments: dict[str, str]) -> dict[str, dict[str, object]]:
    """Run the description with ``arguments``; return the started nodes' packages and parameters.

    Returns:
        node name -> ``{'package', 'executable', 'parameters'}``, the parameters merged over the
        node's files and dictionaries in order (as the node would see them).
    """
    launch, launch_ros = _launch_modules()
    from launch.actions import DeclareLaunchArgument, OpaqueFunction
    from launch.utilities import normalize_to_list_of_substitutions
    from launch.utilities import perform_substitutions

    spec = importlib.util.spec_from_file_location('sim_launch', LAUNCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    description = module.generate_launch_description()
    context = launch.LaunchContext()
    context.launch_configurations.update(arguments)

    def text(value: object) -> str:
        return perform_substitutions(context, normalize_to_list_of_substitutions(value))

    nodes = {}
    entities = list(description.entities)
    while entities:
        entity = entities.pop(0)
        if isinstance(entity, DeclareLaunchArgument):
            entity.execute(context)
            continue
        if isinstance(entity, OpaqueFunction):
            entities[:0] = entity.execute(context) or []
            continue
        if not isinstance(entity, launch_ros.actions.Node):
            continue
        if entity.condition is not None and not entity.condition.evaluate(context):
            continue
        merged: dict[str, object] = {}
        for params in launch_ros.utilities.evaluate_parameters(
                context, entity._Node__parameters):
            if isinstance(params, dict):
                merged.update(params)
                continue
            with open(params, encoding='utf-8') as stream:
                (section,) = yaml.safe_load(stream).values()
            merged.update(section['ros__parameters'])
        entity._perform_substitutions(context)
        nodes[entity.node_name.lstrip('/')] = {
            'package': text(entity.node_package), 'executable': text(entity.node_executable),
            'parameters': merged}
    return nodes


def test_description_starts_the_graph_with_its_parameters() -> None:
    nodes = _described_nodes({})
    from ament_index_python.packages import get_package_share_directory
    from ament_index_python.packages import PackageNotFoundError
    try:
        get_package_share_directory('robot_state_publisher')
        optional = {'robot_state_publisher'}
    except PackageNotFoundError:
        optional = set()
    assert set(nodes) == {'sim_bridge', 'controller', 'dmp_generator'} | optional
    for name in ('sim_bridge', 'controller', 'dmp_generator'):
        assert nodes[name]['package'] == 'hqp_dmp'
        assert nodes[name]['executable'] == name
    bridge = nodes['sim_bridge']['parameters']
    assert bridge['lockstep'] is False and bridge['viewer'] is False
    assert bridge['control_period'] == 0.01
    controller = nodes['controller']['parameters']
    assert controller['use_sim_time'] is True
    assert (controller['stack'], controller['mode']) == ('table_4_4_smooth', 'tracking')
    assert nodes['dmp_generator']['parameters']['use_sim_time'] is True
    if optional:
        from ur10_sim_bridge.model import urdf_text
        publisher = nodes['robot_state_publisher']
        assert publisher['executable'] == 'robot_state_publisher'
        assert publisher['parameters']['robot_description'] == urdf_text(
            resolve_packages=bridge['description_uris'] == 'file')
        assert publisher['parameters']['use_sim_time'] is True


def test_description_arguments_reach_the_nodes() -> None:
    nodes = _described_nodes({'lockstep': 'true', 'record': 'true', 'stack': 'table_4_3',
                              'mode': 'attractor'})
    assert nodes['recorder']['executable'] == 'record'
    assert nodes['recorder']['parameters']['use_sim_time'] is True
    assert nodes['sim_bridge']['parameters']['lockstep'] is True
    controller = nodes['controller']['parameters']
    assert (controller['stack'], controller['mode']) == ('table_4_3', 'attractor')


def test_robot_panda_switches_every_node() -> None:
    """``robot:=panda`` reaches each node's parameters and robot_state_publisher's URDF."""
    nodes = _described_nodes({'robot': 'panda', 'record': 'true'})
    for name in ('sim_bridge', 'controller', 'dmp_generator', 'recorder'):
        assert nodes[name]['parameters']['robot'] == 'panda', name
    if 'robot_state_publisher' in nodes:
        assert 'panda_link7' in nodes['robot_state_publisher']['parameters']['robot_description']
    assert _described_nodes({})['controller']['parameters']['robot'] == 'ur10'
