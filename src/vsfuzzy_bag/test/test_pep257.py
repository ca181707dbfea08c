"""The package's docstrings pass ament_pep257 (ROS 2's pydocstyle conventions)."""

from pathlib import Path

from ament_pep257.main import main
import pytest


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257():
    package = Path(__file__).resolve().parents[1]
    assert main(argv=[str(package)]) == 0, 'found docstring style errors'
