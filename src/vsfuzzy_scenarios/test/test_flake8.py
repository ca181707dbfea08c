"""The package passes ament_flake8 (ROS 2's flake8 configuration: 99 columns, google imports)."""

from pathlib import Path

from ament_flake8.main import main_with_errors
import pytest


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8():
    package = Path(__file__).resolve().parents[1]
    rc, errors = main_with_errors(argv=[str(package)])
    assert rc == 0, f'{len(errors)} code style errors / warnings:\n' + '\n'.join(errors)
