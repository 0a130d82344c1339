"""Stack presets: the YAML files of ``config/stacks`` by name, and loading a stack from one.

The core looks in the source tree's ``config/stacks`` (editable installs, tests) and in the
directories its caller names; an installed package's share directory is the ROS layer's to find
(``hqp_dmp_ros.package_files``), so the core knows no install layout.
"""

import os
from typing import Any, List, Mapping, Optional, Sequence

from hqp_controller.robot_description import RobotDescription
from hqp_controller.stack import Stack
from hqp_controller.yaml_files import safe_load

#: The source tree's presets.
PRESET_DIRECTORY = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                                'config', 'stacks')


def preset_path(preset: str, directories: Sequence[str] = (PRESET_DIRECTORY,)) -> Optional[str]:
    """Return the file of a preset name or YAML path, or None when there is none.

    Args:
        preset: a file path, or a name looked up as ``<directory>/<name>.yaml``.
        directories: where to look for names, first match wins.
    """
    for path in [preset] + [os.path.join(d, f'{preset}.yaml') for d in directories]:
        if os.path.isfile(path):
            return path
    return None


def load_stack(preset: str, overrides: Optional[Mapping[str, Mapping[str, Any]]] = None,
               directories: Sequence[str] = (PRESET_DIRECTORY,),
               robot: Optional[RobotDescription] = None) -> Stack:
    """Load a preset name (``config/stacks/<name>.yaml``) or a YAML file path.

    Args:
        preset: the name or path.
        overrides: per task type and field kind, see ``Stack.from_config``.
        directories: where to look for names.
        robot: the arm the stack controls (see ``Stack.from_config``).

    Raises:
        ValueError: no such preset or file, or a malformed one.
    """
    path = preset_path(preset, directories)
    if path is None:
        raise ValueError(f'no stack preset or file {preset!r}; presets: {presets(directories)}')
    with open(path) as stream:
        return Stack.from_config(safe_load(stream), overrides, robot)


def presets(directories: Sequence[str] = (PRESET_DIRECTORY,)) -> List[str]:
    """Names of the stack presets in ``directories``."""
    names = set()
    for directory in directories:
        if os.path.isdir(directory):
            names.update(n[:-5] for n in os.listdir(directory) if n.endswith('.yaml'))
    return sorted(names)
