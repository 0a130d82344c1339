"""``colcon build`` of the package into a temporary workspace, with colcon from PyPI.

The package's files are copied to ``<tmp>/src/hqp_dmp`` and built with ``--build-base``,
``--install-base`` and ``--log-base`` under the same temporary directory, so nothing is written
into the repository. The install space must then hold what ``ros2 run`` and ``ros2 launch`` look
for: ``lib/hqp_dmp/<executable>`` for every console script, ``share/hqp_dmp`` with
``package.xml``, ``launch/`` and ``config/``, and the ament index marker.
"""

import glob
import json
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import time

from conftest import ROOT
from console_scripts import console_scripts
import pytest

PACKAGE = 'hqp_dmp'
#: Top-level files and data directories that setup.py reads or installs.
PACKAGE_FILES = ('package.xml', 'setup.py', 'setup.cfg', 'resource', 'config', 'launch')
#: Executables the launch file and the README name (``ros2 run hqp_dmp <name>``).
NODE_EXECUTABLES = ('controller', 'dmp_generator', 'sim_bridge', 'record')
#: The ROS node name each executable starts (its log lines read ``[<name>]: ...``).
NODE_NAMES = {'controller': 'controller', 'dmp_generator': 'dmp_generator',
              'sim_bridge': 'sim_bridge', 'record': 'recorder'}
#: Seconds a started executable may take to log its first line (a loaded machine).
START_TIMEOUT = 90.0
#: What the repository must not hold after a build.
BUILD_LEFTOVERS = ('build', 'install', 'log', '*.egg-info')

colcon_core = pytest.importorskip(
    'colcon_core', reason='colcon is not installed (pip install -r requirements-test.txt)')


def _python_packages() -> list[str]:
    """Return the top-level Python packages of the repository (find_packages' roots)."""
    return sorted(name for name in os.listdir(ROOT)
                  if name not in ('test', 'bench')
                  and os.path.isfile(os.path.join(ROOT, name, '__init__.py')))


def _leftovers() -> set[str]:
    """Return the build outputs present at the repository's root."""
    found = set()
    for pattern in BUILD_LEFTOVERS:
        found.update(os.path.basename(p) for p in glob.glob(os.path.join(ROOT, pattern)))
    return found


def _colcon() -> str:
    """Return the colcon executable of this interpreter's environment."""
    path = os.path.join(os.path.dirname(sys.executable), 'colcon')
    if not os.access(path, os.X_OK):
        pytest.skip(f'colcon_core imports but {path} is not an executable')
    return path


def _site_packages(workspace: dict[str, str]) -> str:
    """Return the install space's ``site-packages``."""
    site = glob.glob(os.path.join(workspace['prefix'], 'lib', 'python*', 'site-packages'))
    assert len(site) == 1, site
    return site[0]


def _install_env(workspace: dict[str, str]) -> dict[str, str]:
    """Return the environment a sourced install space gives (``local_setup.sh``'s variables)."""
    # The checks are about what loads from where, not about machine code: the fresh install
    # space has no numba cache yet, and compiling the kernels there takes tens of seconds.
    return dict(os.environ, PYTHONPATH=_site_packages(workspace), NUMBA_DISABLE_JIT='1',
                AMENT_PREFIX_PATH=os.pathsep.join([workspace['prefix'], sys.prefix]))


@pytest.fixture(scope='module')
def workspace(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    """Build the package once with colcon; return the workspace's directories."""
    before = _leftovers()
    root = str(tmp_path_factory.mktemp('colcon_ws'))
    source = os.path.join(root, 'src', PACKAGE)
    os.makedirs(source)
    ignore = shutil.ignore_patterns('__pycache__', '*.pyc')
    for name in PACKAGE_FILES + tuple(_python_packages()):
        path = os.path.join(ROOT, name)
        if os.path.isdir(path):
            shutil.copytree(path, os.path.join(source, name), ignore=ignore)
        else:
            shutil.copy2(path, source)
    dirs = {name: os.path.join(root, name) for name in ('build', 'install', 'log')}
    env = dict(os.environ, COLCON_HOME=os.path.join(root, 'colcon_home'))
    env['PATH'] = os.path.dirname(sys.executable) + os.pathsep + env.get('PATH', '')
    result = subprocess.run(
        [_colcon(), '--log-base', dirs['log'], 'build', '--packages-select', PACKAGE,
         '--base-paths', os.path.join(root, 'src'), '--build-base', dirs['build'],
         '--install-base', dirs['install'], '--event-handlers', 'console_direct-'],
        cwd=root, env=env, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, f'colcon build failed:\n{result.stdout}\n{result.stderr}'
    assert _leftovers() == before, 'colcon build wrote into the repository'
    dirs['root'] = root
    dirs['prefix'] = os.path.join(dirs['install'], PACKAGE)
    dirs['output'] = result.stdout
    return dirs


def test_colcon_reports_the_package_finished(workspace: dict[str, str]) -> None:
    assert f'Finished <<< {PACKAGE}' in workspace['output']
    assert '1 package finished' in workspace['output']


@pytest.mark.parametrize('executable', NODE_EXECUTABLES)
def test_every_node_executable_is_in_lib(workspace: dict[str, str], executable: str) -> None:
    assert executable in console_scripts(), f'{executable} is not a console script'
    path = os.path.join(workspace['prefix'], 'lib', PACKAGE, executable)
    assert os.path.isfile(path), f'{path} is missing'
    assert os.access(path, os.X_OK), f'{path} is not executable'


def test_lib_holds_every_console_script_and_nothing_on_bin(workspace: dict[str, str]) -> None:
    installed = set(os.listdir(os.path.join(workspace['prefix'], 'lib', PACKAGE)))
    assert set(console_scripts()) <= installed
    assert not os.path.exists(os.path.join(workspace['prefix'], 'bin')), \
        'setup.cfg must send scripts to lib/hqp_dmp, where ros2 run looks'


def test_share_holds_package_xml_launch_and_config(workspace: dict[str, str]) -> None:
    share = os.path.join(workspace['prefix'], 'share', PACKAGE)
    with open(os.path.join(ROOT, 'package.xml'), encoding='utf-8') as stream:
        expected = stream.read()
    with open(os.path.join(share, 'package.xml'), encoding='utf-8') as stream:
        assert stream.read() == expected
    for pattern in ('launch/*.launch.py', 'config/*.yaml', 'config/stacks/*.yaml',
                    'config/scenarios/*.yaml'):
        sources = sorted(os.path.relpath(p, ROOT) for p in glob.glob(os.path.join(ROOT, pattern)))
        assert sources, f'the repository has no {pattern}'
        for relative in sources:
            assert os.path.isfile(os.path.join(share, relative)), f'{relative} not installed'


def test_ament_index_marks_the_package(workspace: dict[str, str]) -> None:
    marker = os.path.join(workspace['prefix'], 'share', 'ament_index', 'resource_index',
                          'packages', PACKAGE)
    assert os.path.isfile(marker)


def test_installed_entry_points_load_from_the_install_space(workspace: dict[str, str]) -> None:
    """Each executable's ``module:function`` and the package's config load from the install."""
    site = _site_packages(workspace)
    for package in _python_packages():
        assert os.path.isfile(os.path.join(site, package, '__init__.py')), package
    script = (
        'import importlib, json, sys\n'
        'from ament_index_python.packages import get_package_share_directory\n'
        'found = {}\n'
        'for name, target in json.loads(sys.argv[1]).items():\n'
        '    module, function = target.split(":")\n'
        '    loaded = importlib.import_module(module)\n'
        '    assert callable(getattr(loaded, function)), target\n'
        '    found[name] = loaded.__file__\n'
        'found["share"] = get_package_share_directory("hqp_dmp")\n'
        'found["environment"] = importlib.import_module("hqp_dmp_ros.package_files")'
        '.environment_file()\n'
        'print(json.dumps(found))\n')
    scripts = {name: console_scripts()[name] for name in NODE_EXECUTABLES}
    env = _install_env(workspace)
    result = subprocess.run([sys.executable, '-c', script, json.dumps(scripts)],
                            cwd=workspace['root'], env=env, capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stderr
    found = json.loads(result.stdout.strip().splitlines()[-1])
    share = os.path.join(workspace['prefix'], 'share', PACKAGE)
    assert found.pop('share') == share
    assert found.pop('environment') == os.path.join(share, 'config', 'environment.yaml'), \
        'the installed controller must read the installed config/environment.yaml'
    assert set(found) == set(NODE_EXECUTABLES)
    for name, path in found.items():
        assert path.startswith(site + os.sep), f'{name} loaded {path}, not the install space'


def test_installed_node_executables_start_and_stop_on_sigint(workspace: dict[str, str],
                                                             tmp_path: pathlib.Path) -> None:
    """``ros2 run hqp_dmp <executable>``: each node starts from the install and exits 0."""
    env = _install_env(workspace)
    started = {}
    for executable in NODE_EXECUTABLES:
        log = tmp_path / f'{executable}.log'
        stream = open(log, 'w', encoding='utf-8')
        process = subprocess.Popen(
            [os.path.join(workspace['prefix'], 'lib', PACKAGE, executable)], cwd=tmp_path,
            env=env, stdout=stream, stderr=subprocess.STDOUT)
        started[executable] = (process, log, stream)
    try:
        for executable, (process, log, _) in started.items():
            marker = f'[{NODE_NAMES[executable]}]: '
            deadline = time.monotonic() + START_TIMEOUT
            while marker not in log.read_text(encoding='utf-8'):
                assert process.poll() is None, f'{executable} exited:\n{log.read_text()}'
                assert time.monotonic() < deadline, f'{executable} logged nothing:\n' + \
                    log.read_text(encoding='utf-8')
                time.sleep(0.1)
        for process, _, _ in started.values():
            process.send_signal(signal.SIGINT)
        for executable, (process, log, _) in started.items():
            assert process.wait(timeout=60) == 0, log.read_text(encoding='utf-8')
    finally:
        for process, _, stream in started.values():
            if process.poll() is None:
                process.kill()
                process.wait()
            stream.close()
    assert list(tmp_path.glob('run_*')), 'record wrote no bag in its working directory'
