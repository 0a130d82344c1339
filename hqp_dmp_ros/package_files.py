"""Files shipped with the package (``config/...``): in the source tree or in an install's share.

The cores read configuration from paths they are given (or from the source tree); where an
installed package keeps its files (``<prefix>/share/hqp_dmp``, found through the ament index) is
known here only.
"""

import os
from typing import Dict

from hqp_controller.stack_presets import preset_path

PACKAGE = 'hqp_dmp'


def package_path(*parts: str) -> str:
    """Path of a file shipped with the package (``config/...``), source tree or install.

    Looks in the source tree first (the repository root holds ``config/``), then in the ament
    index's ``share/hqp_dmp``.
    """
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    candidate = os.path.join(root, *parts)
    if os.path.exists(candidate):
        return candidate
    try:
        from ament_index_python.packages import get_package_share_directory
        share = get_package_share_directory(PACKAGE)
    except (ImportError, LookupError, KeyError, ValueError):
        return candidate
    return os.path.join(share, *parts)


def environment_file() -> str:
    """Return the package's ``config/environment.yaml`` (source tree or install)."""
    return package_path('config', 'environment.yaml')


def environment_parameters() -> Dict[str, Dict[str, str]]:
    """Task parameters giving the stack tasks that read the environment the package's file.

    The controller node passes them as ``ControllerConfig.task_parameters``, so its avoidance
    and the simulation (``sim_bridge_node``) read one file, in the source tree or an install.
    """
    path = environment_file()
    return {'environment_avoidance': {'environment': path},
            'self_avoidance': {'environment': path}}


def stack_file(preset: str) -> str:
    """Return the YAML file of a stack preset name or path, unchanged when none is found.

    An unknown name is handed on as it is, so that the controller core refuses it with the list
    of the presets it knows.
    """
    return preset_path(preset, (package_path('config', 'stacks'),)) or preset
