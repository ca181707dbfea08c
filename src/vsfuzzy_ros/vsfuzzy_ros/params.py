"""
Parameters on a ROS node: declaration with descriptors, and reading them back validated.

The specifications, defaults and validation are pure (``vsfuzzy_params``); this module only
turns them into declarations on an rclpy node.
"""

from __future__ import annotations

from typing import Any, Iterable, Mapping

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rcl_interfaces.msg import ParameterType as T
from rclpy.exceptions import InvalidParameterTypeException, ParameterException
from vsfuzzy_params import check_overrides, ParameterError, ParamSpec

__all__ = ['declare_parameters', 'read_parameters']


def declare_parameters(
    node, specs: Iterable[ParamSpec], defaults: Mapping[str, Any]
) -> dict[str, Any]:
    """
    Declare every spec on an rclpy node with a descriptor; returns the validated values.

    Overrides given on the command line or in a --params-file win over ``defaults``.
    """
    types = {
        'double': T.PARAMETER_DOUBLE,
        'int': T.PARAMETER_INTEGER,
        'bool': T.PARAMETER_BOOL,
        'string': T.PARAMETER_STRING,
        'double_array': T.PARAMETER_DOUBLE_ARRAY,
        'string_array': T.PARAMETER_STRING_ARRAY,
    }
    values = {}
    for spec in specs:
        extra = []
        if spec.choices:
            extra.append(f'one of: {", ".join(spec.choices)}')
        if spec.length:
            extra.append(f'{spec.length} values')
        if spec.lo is not None or spec.hi is not None:
            extra.append(f'range {spec.range_text()}')
        desc = ParameterDescriptor(
            name=spec.name,
            type=types[spec.kind],
            read_only=spec.read_only,
            description=spec.description + (f' ({"; ".join(extra)})' if extra else ''),
            additional_constraints='; '.join(extra),
        )
        # Ranges in the descriptor only for scalars with both ends (rclpy enforces them itself).
        if (
            spec.kind == 'double'
            and spec.lo is not None
            and spec.hi is not None
            and not spec.lo_exclusive
        ):
            desc.floating_point_range = [
                FloatingPointRange(from_value=float(spec.lo), to_value=float(spec.hi), step=0.0)
            ]
        if spec.kind == 'int' and spec.lo is not None and spec.hi is not None:
            desc.integer_range = [
                IntegerRange(from_value=int(spec.lo), to_value=int(spec.hi), step=1)
            ]
        if spec.name not in defaults:
            raise ParameterError(spec.name, 'no default in the configuration file')
        default = defaults[spec.name]
        if spec.kind == 'double_array':
            default = [float(v) for v in default]
        elif spec.kind == 'double':
            default = float(default)
        try:
            param = node.declare_parameter(spec.name, default, desc)
        except (ParameterException, InvalidParameterTypeException) as exc:
            # rclpy enforces the descriptor's range and type itself for overrides.
            raise ParameterError(spec.name, str(exc).split('. Reason: ')[-1]) from exc
        values[spec.name] = spec.check(param.value)
    check_overrides(getattr(node, '_parameter_overrides', {}), [s.name for s in specs])
    return values


def read_parameters(node, specs: Iterable[ParamSpec]) -> dict[str, Any]:
    """Return current values of declared parameters, validated."""
    return {s.name: s.check(node.get_parameter(s.name).value) for s in specs}
