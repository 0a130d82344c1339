"""The layer rule of docs/architecture.md: cores without ROS, imports only downwards, no circles.

Every import statement of the package's modules is read from their source (also those inside
functions), so an import that runs only on some path counts too.
"""

import ast
import json
import os
import subprocess
import sys

from conftest import ROOT
import pytest

#: Rank of each top-level package: a module may import its own package and lower ranks only.
RANKS = {
    'hqp_controller': 0,
    'dmp_generator': 1,
    'ur10_sim_bridge': 1,
    'hqp_dmp_ros': 2,
    'hqp_dmp': 3,
}
#: The cores: usable as libraries without a ROS installation.
CORES = ('hqp_controller', 'dmp_generator', 'ur10_sim_bridge')
#: Top-level modules of ROS itself (the message packages are any ``*_msgs``).
ROS_MODULES = {'rclpy', 'rcl_interfaces', 'builtin_interfaces', 'ament_index_python', 'launch',
               'launch_ros', 'rosidl_runtime_py'}


def imported_modules(source: str) -> set[str]:
    """Return the dotted names of the modules a source text imports (absolute imports)."""
    found = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add(node.module)
            found.update(f'{node.module}.{alias.name}' for alias in node.names)
    return found


def is_ros(module: str) -> bool:
    """Whether a dotted module name belongs to ROS (rclpy, a message package, ...)."""
    top = module.split('.')[0]
    return top in ROS_MODULES or top.endswith('_msgs')


def layer_violations(package: str, imports: set[str]) -> list[str]:
    """Return what a module of ``package`` importing ``imports`` breaks of the rule."""
    problems = []
    for module in sorted(imports):
        top = module.split('.')[0]
        if package in CORES and is_ros(module):
            problems.append(f'core imports ROS: {module}')
        elif top in RANKS and top != package and RANKS[top] >= RANKS[package]:
            problems.append(f'imports upward or sideways: {module}')
    return problems


def _modules() -> dict[str, str]:
    """Return dotted module name -> file of every module of the ranked packages and subpackages."""
    modules = {}
    for package in RANKS:
        top = os.path.join(ROOT, package)
        for directory, folders, names in os.walk(top):
            folders[:] = sorted(f for f in folders
                                if os.path.isfile(os.path.join(directory, f, '__init__.py')))
            dotted_package = os.path.relpath(directory, ROOT).replace(os.sep, '.')
            for name in sorted(names):
                if name.endswith('.py'):
                    dotted = (dotted_package if name == '__init__.py'
                              else f'{dotted_package}.{name[:-3]}')
                    modules[dotted] = os.path.join(directory, name)
    return modules


MODULES = _modules()


def _imports(path: str) -> set[str]:
    with open(path, encoding='utf-8') as stream:
        return imported_modules(stream.read())


@pytest.mark.parametrize('module', sorted(MODULES))
def test_a_module_imports_only_its_own_layer_and_the_ones_below(module: str) -> None:
    assert layer_violations(module.split('.')[0], _imports(MODULES[module])) == []


def test_the_rule_catches_a_core_importing_rclpy_and_an_upward_import() -> None:
    source = 'import numpy\n\ndef f():\n    from rclpy.node import Node\n    return Node\n'
    assert layer_violations('hqp_controller', imported_modules(source)) == [
        'core imports ROS: rclpy.node', 'core imports ROS: rclpy.node.Node']
    assert layer_violations('dmp_generator', {'std_msgs.msg'}) == [
        'core imports ROS: std_msgs.msg']
    assert layer_violations('hqp_dmp_ros', {'hqp_dmp.run'}) == [
        'imports upward or sideways: hqp_dmp.run']
    assert layer_violations('ur10_sim_bridge', {'dmp_generator.dmp'}) == [
        'imports upward or sideways: dmp_generator.dmp']
    assert layer_violations('hqp_dmp', {'rclpy', 'hqp_dmp_ros.spin', 'hqp_controller.hqp'}) == []


def test_no_modules_import_each_other_in_a_circle() -> None:
    edges = {}
    for module, path in MODULES.items():
        edges[module] = {name if name in MODULES else name.rsplit('.', 1)[0]
                         for name in _imports(path)} & set(MODULES) - {module}
    state: dict[str, int] = {}

    def visit(module: str, trail: list[str]) -> None:
        state[module] = 1
        for target in sorted(edges[module]):
            if state.get(target) == 1:
                raise AssertionError('circle: ' + ' -> '.join(
                    trail[trail.index(target):] + [target]))
            if target not in state:
                visit(target, trail + [target])
        state[module] = 2

    for module in sorted(MODULES):
        if module not in state:
            visit(module, [module])


#: Importing every core module while recording the data files opened (numba's cache is not one).
_IMPORT_CORES = """
import builtins, importlib, io, json, pkgutil
opened, real = [], builtins.open
def spy(file, *args, **kwargs):
    if str(file).endswith(('.yaml', '.urdf', '.csv', '.mcap', '.xml')):
        opened.append(str(file))
    return real(file, *args, **kwargs)
builtins.open = io.open = spy
for package in %r:
    importlib.import_module(package)
    for info in pkgutil.walk_packages(importlib.import_module(package).__path__, package + '.'):
        if not info.name.endswith('_aot_kernels'):
            importlib.import_module(info.name)
print(json.dumps(opened))
"""


def test_the_cores_read_no_file_when_imported() -> None:
    """Configuration (the environment, stacks, robots) is read when a caller asks, by path."""
    result = subprocess.run([sys.executable, '-c', _IMPORT_CORES % (CORES,)], cwd=ROOT,
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout.strip().splitlines()[-1]) == []
