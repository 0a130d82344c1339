"""Files shipped with the package (``config/...``): in the source tree or in an install's share.

The cores read configuration from paths they are given (or from the source tree); where an
installed package keeps its files (``<prefix>/share/hqp_dmp``, found through the ament index) is
known here only.
"""

import os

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


def stack_file(preset: str) -> str:
    """Return the YAML file of a stack preset name or path, unchanged when none is found.

    An unknown name is handed on as it is, so that the controller core refuses it with the list
    of the presets it knows.
    """
    return preset_path(preset, (package_path('config', 'stacks'),)) or preset
