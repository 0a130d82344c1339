"""The package's console scripts as setup.py declares them, for the colcon and launch tests."""

import ast
import os

from conftest import ROOT


def console_scripts() -> dict[str, str]:
    """Return setup.py's console scripts: name -> ``module:function``."""
    tree = ast.parse(open(os.path.join(ROOT, 'setup.py'), encoding='utf-8').read())
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict):
            for key, value in zip(node.keys, node.values):
                if isinstance(key, ast.Constant) and key.value == 'console_scripts':
                    entries = ast.literal_eval(value)
                    return dict(e.replace(' ', '').split('=', 1) for e in entries)
    raise AssertionError('setup.py declares no console_scripts')
