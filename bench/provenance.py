"""What a benchmark report says about the tree and the machine load it was timed on."""

import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from hqp_dmp.run_metadata import git_commit  # noqa: E402
from results_file import machine_line  # noqa: E402


def provenance() -> str:
    """Return the commit of the tree being timed and the load average now (1, 5, 15 min)."""
    commit = git_commit(ROOT) or 'unknown (not a git checkout)'
    load = ', '.join(f'{value:.1f}' for value in os.getloadavg())
    return f'Commit: {commit}; load average (1, 5, 15 min): {load}.'


def report_head(title: str, command: str) -> list[str]:
    """Return a report's first lines: its title, the command, the machine and the provenance."""
    return [f'# {title}', '', f'Command: `{command}`', '', machine_line(), '', provenance(), '']
