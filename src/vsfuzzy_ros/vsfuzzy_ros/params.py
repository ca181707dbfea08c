"""
Parameters on a ROS node: declaration with descriptors, runtime changes, reading them back.

The specifications, defaults and validation are pure (``vsfuzzy_params``); this module only
turns them into declarations on an rclpy node.
"""

from __future__ import annotations

from typing import Any, Callable, Iterable, Mapping

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rcl_interfaces.msg import ParameterType as T
from rclpy.exceptions import InvalidParameterTypeException, ParameterException
from vsfuzzy_params import check_overrides, ParameterError, ParamSpec, validate

__all__ = ['LiveParameters', 'declare_parameters', 'read_parameters']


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
        'int_array': T.PARAMETER_INTEGER_ARRAY,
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
        elif spec.kind == 'int_array':
            default = [int(v) for v in default]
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


class LiveParameters:
    """
    Runtime changes of a node's parameters as a validated set: refused with the reason, or applied.

    ``check(candidate, changed)`` may raise ParameterError / ValueError: the change is refused
    with its message and nothing changes.  ``apply(values, changed)`` gets the new validated set
    once rclpy has stored it.  ``fixed`` maps the names that cannot change while the node runs to
    the reason given.  Read-only parameters are refused by rclpy itself (their descriptors).
    """

    def __init__(
        self,
        node,
        specs: Iterable[ParamSpec],
        values: Mapping[str, Any],
        *,
        apply: Callable[[dict[str, Any], set[str]], None],
        check: Callable[[dict[str, Any], dict[str, Any]], None] | None = None,
        fixed: Mapping[str, str] | None = None,
    ) -> None:
        self.node = node
        self.specs = tuple(specs)
        self.values = dict(values)
        self._apply, self._check, self.fixed = apply, check, dict(fixed or {})
        node.add_on_set_parameters_callback(self._on_set)
        node.add_post_set_parameters_callback(self._on_post_set)

    def _on_set(self, params) -> SetParametersResult:
        changed = {p.name: p.value for p in params}
        fixed = sorted(set(changed) & set(self.fixed))
        if fixed:
            return SetParametersResult(successful=False, reason=self.fixed[fixed[0]])
        try:
            candidate = validate(self.specs, {**self.values, **changed})
            if self._check is not None:
                self._check(candidate, changed)
        except (ParameterError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _on_post_set(self, params) -> None:
        changed = {p.name: p.value for p in params}
        self.values = validate(self.specs, {**self.values, **changed})
        self._apply(self.values, set(changed))
        self.node.get_logger().info('parameters updated: ' + ', '.join(changed))
