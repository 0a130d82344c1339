"""Docstring style (ament_pep257) as a test.

The package writes Google-style docstrings (Args:/Returns:), so the check runs with pydocstyle's
``google`` convention instead of ament's numpy-flavoured default, keeping ament's exemptions for
missing docstrings (D100-D107), as ament_flake8's configuration does.
"""

from ament_pep257.main import main
from conftest import LINTED_PATHS
import pytest

MISSING_DOCSTRING = ['D100', 'D101', 'D102', 'D103', 'D104', 'D105', 'D106', 'D107']


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257():
    rc = main(
        argv=['--convention', 'google', '--add-ignore', *MISSING_DOCSTRING, '--', *LINTED_PATHS])
    assert rc == 0, 'Found docstring style errors'
