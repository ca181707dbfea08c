"""Parameter specs without ROS: validation, parameter files, unknown names, command-line types."""

import argparse
import sys

import pytest
from vsfuzzy_params import (
    check_overrides,
    load_parameter_file,
    packaged_parameters,
    ParameterError,
    ParamSpec,
    validate,
)
from vsfuzzy_params.cli import number

SPECS = [
    ParamSpec('gain', 'double', 'a gain', lo=0.0, hi=10.0),
    ParamSpec('mode', 'string', 'a mode', choices=('a', 'b')),
]


def test_validate_names_the_parameter_and_its_range():
    assert validate(SPECS, {'gain': 2, 'mode': 'a'}) == {'gain': 2.0, 'mode': 'a'}
    with pytest.raises(ParameterError, match=r'gain.*above the range \[0.0, 10.0\]'):
        validate(SPECS, {'gain': 11.0, 'mode': 'a'})
    with pytest.raises(ParameterError, match='unknown parameter'):
        validate(SPECS, {'gian': 1.0}, require_all=False)
    with pytest.raises(ParameterError, match='missing'):
        validate(SPECS, {'gain': 1.0})


def test_an_unknown_override_names_the_nearest_parameter():
    check_overrides({'gain': 1.0, 'use_sim_time': True}, ['gain', 'mode'])
    with pytest.raises(ParameterError, match="did you mean 'gain'"):
        check_overrides({'gian': 1.0}, ['gain', 'mode'])


def test_parameter_files_are_flattened_per_node(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text(
        '/**:\n  ros__parameters:\n    a: {b: 1}\n'
        'other:\n  ros__parameters:\n    c: 2\n'
        'node:\n  ros__parameters:\n    d: 3\n'
    )
    assert load_parameter_file(path, 'node') == {'a.b': 1, 'd': 3}
    with pytest.raises(ParameterError, match='cannot read'):
        load_parameter_file(tmp_path / 'missing.yaml')


def test_node_defaults_come_from_the_share_directory_found_via_the_ament_index(
    tmp_path, monkeypatch
):
    (tmp_path / 'share' / 'ament_index' / 'resource_index' / 'packages').mkdir(parents=True)
    (tmp_path / 'share' / 'ament_index' / 'resource_index' / 'packages' / 'fake_pkg').touch()
    (tmp_path / 'share' / 'fake_pkg' / 'config').mkdir(parents=True)
    (tmp_path / 'share' / 'fake_pkg' / 'config' / 'node.yaml').write_text(
        '/**:\n  ros__parameters:\n    gain: 3.0\n'
    )
    monkeypatch.setenv('AMENT_PREFIX_PATH', str(tmp_path))
    assert packaged_parameters('fake_pkg', 'node.yaml') == {'gain': 3.0}
    with pytest.raises(ParameterError, match='not installed'):
        packaged_parameters('no_such_package', 'x.yaml')


def test_the_package_imports_no_ros_client_library():
    import subprocess

    code = 'import sys, vsfuzzy_params, vsfuzzy_params.cli; print("rclpy" in sys.modules)'
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == 'False'


def test_command_line_numbers_are_checked():
    parse = number(0.0, 1.0)
    assert parse('0.5') == 0.5
    for bad in ('nan', '2', 'x'):
        with pytest.raises(argparse.ArgumentTypeError):
            parse(bad)
