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
    read_yaml_file,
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


# ---- numbers as YAML 1.2 and ROS's parameter files (yaml-cpp) read them ----------------------


@pytest.mark.parametrize(
    'text, value',
    [
        ('1.0e9', 1.0e9),
        ('1e9', 1.0e9),
        ('-2E-3', -2.0e-3),
        ('+5', 5),
        ('+5.', 5.0),
        ('.5', 0.5),
        ('-.5e1', -5.0),
        ('1_000.5', 1000.5),
        ('7', 7),
    ],
)
def test_numbers_in_a_yaml_file_read_as_yaml_1_2_does(tmp_path, text, value):
    from vsfuzzy_params import load_parameter_file

    path = tmp_path / 'p.yaml'
    path.write_text(f'/**:\n  ros__parameters:\n    x: {text}\n    y: ["a", {text}]\n')
    params = load_parameter_file(path)
    assert params['x'] == value and type(params['x']) is type(value)
    assert params['y'] == ['a', value]
    assert ParamSpec('x', 'double', 'a length [m]', lo=-1e10, hi=1e10).check(params['x']) == value


@pytest.mark.parametrize('text', ['.inf', '-.inf', '+.Inf', '.INF', '.nan', '.NaN', '.NAN'])
def test_inf_and_nan_in_a_yaml_file_are_refused_naming_their_key(tmp_path, text):
    path = tmp_path / 'p.yaml'
    path.write_text(f'/**:\n  ros__parameters:\n    arm:\n      gains: [1.0, {text}]\n')
    with pytest.raises(ParameterError) as info:
        read_yaml_file(path)
    message = str(info.value)
    assert message.startswith("parameter 'arm.gains[1]': ")
    assert 'is not a finite number' in message and '\n' not in message


def test_strings_that_only_look_like_numbers_stay_strings(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text('a: "1e9"\nb: e9\nc: 1e\nd: inf\ne: nan\nf: 1.2.3\n')
    assert read_yaml_file(path) == {
        'a': '1e9', 'b': 'e9', 'c': '1e', 'd': 'inf', 'e': 'nan', 'f': '1.2.3'
    }


# ---- a refused value is named, not echoed ------------------------------------------------------


def test_a_refused_array_is_named_by_its_first_values_and_its_length():
    from vsfuzzy_params import abbreviate

    assert abbreviate(list(range(25_000))) == '[0, 1, 2, 3, ...] (25000 values)'
    assert abbreviate([1.5, 2.5]) == '[1.5, 2.5]'
    assert abbreviate('x' * 5000).endswith('... (5000 characters)')
    assert len(abbreviate('x' * 5000)) < 100
    assert abbreviate({'k': [0] * 1000}) == "{'k': [0, 0, 0, 0, ...] (1000 values)}"
    spec = ParamSpec('names', 'string_array', 'joint names')
    with pytest.raises(ParameterError) as info:
        spec.check([0.5] * 25_000)
    assert len(str(info.value)) < 120, str(info.value)
    assert '(25000 values)' in str(info.value)
