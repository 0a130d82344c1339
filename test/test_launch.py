"""The launch file names only executables and configuration files the package installs.

There is no ``launch`` package here, so the file is read as Python source, not run.
"""

import ast
import os

from conftest import ROOT
import pytest
import yaml

LAUNCH = os.path.join(ROOT, 'launch', 'sim.launch.py')


def _console_scripts() -> dict[str, str]:
    tree = ast.parse(open(os.path.join(ROOT, 'setup.py'), encoding='utf-8').read())
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict):
            for key, value in zip(node.keys, node.values):
                if isinstance(key, ast.Constant) and key.value == 'console_scripts':
                    entries = ast.literal_eval(value)
                    return dict(e.replace(' ', '').split('=', 1) for e in entries)
    raise AssertionError('setup.py declares no console_scripts')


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
    scripts = _console_scripts()
    nodes = _launched_nodes()
    assert len(nodes) >= 3
    executables = set()
    for node in nodes:
        assert ast.literal_eval(node['package']) == 'hqp_dmp'
        executable = ast.literal_eval(node['executable'])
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
