"""
Parameter specifications, defaults, validation and command-line value types (pure Python).

No rclpy: the pure cores (planner, controller laws, plant) validate their settings with it and
install and test without ROS.  ``vsfuzzy_ros.params`` declares the specs on a node.
"""

from .spec import (
    abbreviate,
    check_overrides,
    FileRefused,
    load_parameter_file,
    packaged_parameters,
    ParameterError,
    ParamSpec,
    read_bounded_text,
    read_data_file,
    read_yaml_file,
    STANDARD_PARAMETERS,
    validate,
    YamlLoader,
)

__all__ = [
    'abbreviate',
    'YamlLoader',
    'ParamSpec',
    'ParameterError',
    'STANDARD_PARAMETERS',
    'check_overrides',
    'FileRefused',
    'read_data_file',
    'read_bounded_text',
    'load_parameter_file',
    'packaged_parameters',
    'read_yaml_file',
    'validate',
]
