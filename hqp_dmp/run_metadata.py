"""What a recording says about the run that made it: scenario, its YAML, git commit, parameters.

:func:`describe_run` gives string key/values; the recorder (parameter ``run_metadata``, JSON)
writes them into the bag's ``custom_data`` (``metadata.yaml`` and ``serialized_metadata``) and
into the MCAP metadata record ``hqp_dmp``, so a bag still tells what it is once copied away from
the repository.
"""

import json
import os
import subprocess
from typing import Any, Mapping

_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def git_commit(path: str = _ROOT) -> str:
    """Return the checkout's commit (``-dirty`` if modified), or ``''`` outside a git checkout."""
    try:
        commit = subprocess.run(['git', 'rev-parse', 'HEAD'], cwd=path, capture_output=True,
                                text=True, timeout=5.0, check=True).stdout.strip()
        dirty = subprocess.run(['git', 'status', '--porcelain', '--untracked-files=no'],
                               cwd=path, capture_output=True, text=True, timeout=5.0,
                               check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return ''
    return commit + ('-dirty' if dirty else '')


def describe_run(name: str, source: str, parameters: Mapping[str, Mapping[str, Any]]
                 ) -> dict[str, str]:
    """Return the run's description as string key/values.

    Args:
        name: Scenario name.
        source: The scenario file ('' if made in code); its text is included.
        parameters: Node name to the parameters the run gave it.
    """
    text = ''
    if source and os.path.isfile(source):
        with open(source, encoding='utf-8') as stream:
            text = stream.read()
    return {
        'scenario': name,
        'scenario_file': source,
        'scenario_yaml': text,
        'git_commit': git_commit(),
        'parameters': json.dumps(parameters, sort_keys=True, default=str),
    }
