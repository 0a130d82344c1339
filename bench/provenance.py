"""What a benchmark report says about the tree and the machine load it was timed on."""

import os
import subprocess

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def provenance() -> str:
    """Return the commit of the tree being timed and the load average now (1, 5, 15 min)."""
    try:
        commit = subprocess.run(['git', 'rev-parse', '--short', 'HEAD'], cwd=ROOT, check=True,
                                capture_output=True, text=True).stdout.strip()
        dirty = subprocess.run(['git', 'status', '--porcelain', '--untracked-files=no'],
                               cwd=ROOT, check=True, capture_output=True, text=True).stdout
        commit += ' (with uncommitted changes)' if dirty.strip() else ''
    except (OSError, subprocess.CalledProcessError):
        commit = 'unknown (not a git checkout)'
    load = ', '.join(f'{value:.1f}' for value in os.getloadavg())
    return f'Commit: {commit}; load average (1, 5, 15 min): {load}.'
