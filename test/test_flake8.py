"""ROS 2 code style (ament_flake8, the ROS default configuration) as a test."""

from ament_flake8.main import main_with_errors
from conftest import LINTED_PATHS
import pytest


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8():
    rc, errors = main_with_errors(argv=LINTED_PATHS)
    assert rc == 0, 'Found %d code style errors / warnings:\n' % len(errors) + '\n'.join(errors)
