"""
Parameter specifications shared by the project's nodes: name, type, description, range, choices.

Each node lists its parameters once as :class:`ParamSpec` objects; the defaults come from the
node's YAML file in its package's ``config/`` (ROS 2 parameter-file format, installed to
``share/<package>/config/``), so a value lives in one place.  Validation is pure Python: used at
start-up, on every runtime change, and by the in-process experiment runner.  Declaring the specs
on a node is ``vsfuzzy_ros.params.declare_parameters``.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from pathlib import Path
import re
from typing import Any, Iterable, Mapping, Sequence

import yaml

__all__ = [
    'ParamSpec',
    'ParameterError',
    'load_parameter_file',
    'read_yaml_file',
    'read_bounded_text',
    'FileRefused',
    'packaged_parameters',
    'validate',
    'check_overrides',
    'STANDARD_PARAMETERS',
    'MAX_PARAMETER_FILE_BYTES',
    'abbreviate',
    'YamlLoader',
]

# A parameter file larger than this is refused before it is parsed: the project's own are under
# 10 KiB, and a YAML parser's time and memory grow with the input (a 50 MB file took minutes and
# gigabytes).  With libyaml a file at the limit parses in milliseconds.
MAX_PARAMETER_FILE_BYTES = 1 << 20
MAX_PARAMETERS = 10_000  # names in one file (also bounds a tree of YAML aliases)
MAX_DEPTH = 16  # levels of nesting

KINDS = ('double', 'int', 'bool', 'string', 'double_array', 'int_array', 'string_array')


def abbreviate(value: Any, items: int = 4, chars: int = 60) -> str:
    """
    ``repr`` of a value, short enough for a one-line error.

    A sequence longer than ``items`` shows its first ``items`` and its length, a string longer than
    ``chars`` its start and its length: a refused 25 000-value array is named, not echoed.
    """
    if isinstance(value, (str, bytes)):
        text = repr(value)
        return text if len(text) <= chars else f'{text[:chars]}... ({len(value)} characters)'
    if isinstance(value, Mapping):
        if len(value) <= items:
            return '{' + ', '.join(f'{k!r}: {abbreviate(v)}' for k, v in value.items()) + '}'
        return f'a mapping of {len(value)} keys'
    if isinstance(value, Sequence) or (hasattr(value, '__len__') and hasattr(value, 'tolist')):
        seq = list(value)
        head = ', '.join(abbreviate(v, items, chars) for v in seq[:items])
        return f'[{head}]' if len(seq) <= items else f'[{head}, ...] ({len(seq)} values)'
    text = repr(value)
    return text if len(text) <= chars else f'{text[:chars]}... ({len(text)} characters)'


class ParameterError(ValueError):
    """A parameter value is out of range, of the wrong type, or unknown; the message names it."""

    def __init__(self, name: str, message: str) -> None:
        super().__init__(f"parameter '{name}': {message}")
        self.name = name


@dataclass(frozen=True)
class ParamSpec:
    name: str
    kind: str
    description: str
    lo: float | None = None  # inclusive range for numbers (each element for arrays)
    hi: float | None = None
    choices: tuple[str, ...] = ()
    length: int | None = None  # required length of an array
    read_only: bool = False  # cannot change after start-up
    lo_exclusive: bool = False  # lo itself not allowed (e.g. a time step > 0)

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f'{self.name}: unknown kind {self.kind}')

    def check(self, value: Any) -> Any:
        """Return the value normalised to the spec's type, or ParameterError."""
        kind = self.kind
        if kind in ('double', 'int'):
            value = self._number(value, kind == 'int')
        elif kind == 'bool':
            if not isinstance(value, bool):
                raise ParameterError(self.name, f'expected true or false, got {abbreviate(value)}')
        elif kind == 'string':
            if not isinstance(value, str):
                raise ParameterError(self.name, f'expected a string, got {abbreviate(value)}')
            if self.choices and value not in self.choices:
                raise ParameterError(
                    self.name, f"{abbreviate(value)} is not one of {', '.join(self.choices)}"
                )
        else:
            if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
                try:
                    value = list(value)
                except TypeError:
                    raise ParameterError(
                        self.name, f'expected a list, got {abbreviate(value)}'
                    ) from None
            if self.length is not None and len(value) != self.length:
                raise ParameterError(self.name, f'expected {self.length} values, got {len(value)}')
            if kind in ('double_array', 'int_array'):
                value = [self._number(v, kind == 'int_array') for v in value]
            else:
                if not all(isinstance(v, str) for v in value):
                    raise ParameterError(
                        self.name, f'expected a list of strings, got {abbreviate(value)}'
                    )
                value = list(value)
        return value

    def _number(self, value: Any, integer: bool) -> float | int:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(self.name, f'expected a number, got {abbreviate(value)}')
        if integer and float(value) != int(value):
            raise ParameterError(self.name, f'expected a whole number, got {abbreviate(value)}')
        value = int(value) if integer else float(value)
        if not math.isfinite(value):
            raise ParameterError(self.name, f'must be finite, got {value}')
        if self.lo is not None and (value < self.lo or (self.lo_exclusive and value == self.lo)):
            raise ParameterError(self.name, f'{value} is below the range {self.range_text()}')
        if self.hi is not None and value > self.hi:
            raise ParameterError(self.name, f'{value} is above the range {self.range_text()}')
        return value

    def range_text(self) -> str:
        left = '(' if self.lo_exclusive else '['
        lo = '-inf' if self.lo is None else self.lo
        hi = 'inf' if self.hi is None else self.hi
        return f'{left}{lo}, {hi}]'


def load_parameter_file(path: str | Path, node_name: str | None = None) -> dict[str, Any]:
    """
    Read a ROS 2 parameter file as a flat {dotted.name: value}.

    Only the ``/**`` and ``node_name`` sections are read.
    """
    data = read_yaml_file(path)
    if not isinstance(data, Mapping):
        raise ParameterError('params-file', f'{path}: expected a mapping of node names')
    flat: dict[str, Any] = {}
    for section, body in data.items():
        if section not in ('/**', node_name, f'/{node_name}') or not isinstance(body, Mapping):
            continue
        params = body.get('ros__parameters')
        if not isinstance(params, Mapping):
            raise ParameterError(
                'params-file', f"{path}: section '{section}' has no ros__parameters"
            )
        _flatten(params, '', flat)
    return flat


class YamlLoader(getattr(yaml, 'CSafeLoader', yaml.SafeLoader)):
    """
    A safe YAML loader that reads numbers as YAML 1.2 and ROS's parameter files (yaml-cpp) do.

    PyYAML's YAML 1.1 resolver takes ``1e9`` and ``-2E-3`` (no dot, or no sign in the exponent)
    for strings; here they are floats, as are ``1.0e9``, ``.5`` and ``+5.``.  ``.inf`` and
    ``.nan`` (any spelling) still read as floats so that :func:`read_yaml_file` can refuse them
    naming their key.
    """


YamlLoader.yaml_implicit_resolvers = {
    first: [(tag, rx) for tag, rx in resolvers if tag != 'tag:yaml.org,2002:float']
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
YamlLoader.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(
        r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
        |[-+]?(?:[0-9][0-9_]*)[eE][-+]?[0-9]+
        |[-+]?\.[0-9][0-9_]*(?:[eE][-+]?[0-9]+)?
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
        re.X,
    ),
    list('-+0123456789.'),
)


def _non_finite(tree: Any, prefix: str = '') -> tuple[str, float] | None:
    """Return the first (dotted key, value) of a tree whose value is an infinite or NaN float."""
    if isinstance(tree, float) and not math.isfinite(tree):
        return prefix or '(the document)', tree
    items = tree.items() if isinstance(tree, Mapping) else None
    if items is None and isinstance(tree, list):
        items = ((f'[{i}]', v) for i, v in enumerate(tree))
    for key, value in items or ():
        name = f'{prefix}{key}' if str(key).startswith('[') or not prefix else f'{prefix}.{key}'
        found = _non_finite(value, name)
        if found:
            return found
    return None


class FileRefused(ValueError):
    """A file is refused before it is parsed; the message names the file and why."""


def read_bounded_text(path: str | Path, limit: int = MAX_PARAMETER_FILE_BYTES) -> str:
    """
    Return a text file's content, read within bounds; :class:`FileRefused` (one line) otherwise.

    Refused: not a regular file (a FIFO would block, a device never end), larger than ``limit``
    bytes, not UTF-8.  What every configuration file of the project (parameter files, the robot
    model, a rule base) is read with.
    """
    import stat

    path = Path(path)
    try:
        mode = path.stat().st_mode
    except OSError as exc:
        raise FileRefused(f'cannot read {path}: {exc.strerror}') from None
    if not stat.S_ISREG(mode):
        raise FileRefused(f'{path} is not a regular file')
    try:
        with path.open('rb') as f:
            raw = f.read(limit + 1)
    except OSError as exc:
        raise FileRefused(f'cannot read {path}: {exc.strerror}') from None
    if len(raw) > limit:
        raise FileRefused(f'{path} is larger than {limit // 1024} KiB')
    try:
        return raw.decode('utf-8')
    except UnicodeDecodeError as exc:
        raise FileRefused(
            f'{path} is not UTF-8 text (byte {exc.start}: {raw[exc.start]:#04x})'
        ) from None


def read_data_file(
    path: str | Path | None,
    *,
    package: str,
    name: str,
    limit: int,
    error: type[Exception],
    what: str,
) -> tuple[Any, str]:
    """
    Return (YAML data, origin) of a data file: ``path``, or the package's ``data/NAME`` if None.

    The file is read within ``limit`` bytes (:func:`read_bounded_text`), numbers as YAML 1.2
    (:class:`YamlLoader`); a refusal or bad YAML raises ``error`` (one line naming ``what`` or the
    origin).  The origin names the file in the caller's own errors about its content.
    """
    if path is None:
        from importlib import resources

        text = resources.files(package).joinpath('data', name).read_text()
        origin = f'{package}/data/{name}'
    else:
        try:
            text = read_bounded_text(path, limit)
        except FileRefused as exc:
            raise error(f'{what}: {exc}') from None
        origin = str(path)
    try:
        return yaml.load(text, Loader=YamlLoader), origin  # noqa: S506 - a safe loader
    except yaml.YAMLError as exc:
        raise error(f'{origin} is not valid YAML: {exc}') from exc


def read_yaml_file(path: str | Path, what: str = 'params-file'):
    """
    Return the YAML of a file, read within bounds; ParameterError (one line) otherwise.

    Refused before parsing as :func:`read_bounded_text` refuses (at
    :data:`MAX_PARAMETER_FILE_BYTES`).  ``what`` names the input in the error.
    Numbers read as YAML 1.2 (:class:`YamlLoader`); ``.inf`` or ``.nan`` anywhere is refused
    naming its key.
    """
    path = Path(path)
    try:
        text = read_bounded_text(path)
    except FileRefused as exc:
        message = str(exc)
        if message.endswith(' KiB'):
            message += ': not a parameter file'
        raise ParameterError(what, message) from None
    try:
        data = yaml.load(text, Loader=YamlLoader)  # noqa: S506 - a safe loader
    except yaml.YAMLError as exc:
        raise ParameterError(what, f'{path} is not valid YAML: {exc}') from exc
    except RecursionError:
        raise ParameterError(what, f'{path}: nested too deeply') from None
    bad = _non_finite(data)
    if bad is not None:
        key = re.sub(r'^[^.]*\.ros__parameters\.', '', bad[0])  # a parameter file's node section
        raise ParameterError(
            key, f'{bad[1]} in {path} is not a finite number (.inf and .nan are refused)'
        )
    return data


def packaged_parameters(package: str, filename: str) -> dict[str, Any]:
    """
    Return a node's defaults: ``share/<package>/config/<filename>``, found via the ament index.

    The one copy of the defaults is the package's ``config/<filename>``, installed there.
    """
    from ament_index_python.packages import get_package_share_directory, PackageNotFoundError

    try:
        share = Path(get_package_share_directory(package))
    except PackageNotFoundError as exc:
        raise ParameterError(
            'params-file', f'package {package} is not installed (source install/setup.bash)'
        ) from exc
    return load_parameter_file(share / 'config' / filename)


def _flatten(tree: Mapping[str, Any], prefix: str, out: dict[str, Any], depth: int = 0) -> None:
    if depth > MAX_DEPTH:
        raise ParameterError(prefix.rstrip('.'), f'nested deeper than {MAX_DEPTH} levels')
    for key, value in tree.items():
        name = f'{prefix}{key}'
        if isinstance(value, Mapping):
            _flatten(value, name + '.', out, depth + 1)
        else:
            if len(out) >= MAX_PARAMETERS:
                raise ParameterError('params-file', f'more than {MAX_PARAMETERS} parameters')
            out[name] = value


def validate(
    specs: Iterable[ParamSpec], values: Mapping[str, Any], *, require_all: bool = True
) -> dict[str, Any]:
    """
    Check every value against its spec.

    Unknown names and (optionally) missing ones are errors.
    """
    specs = {s.name: s for s in specs}
    unknown = sorted(set(values) - set(specs))
    if unknown:
        raise ParameterError(unknown[0], f'unknown parameter (known: {", ".join(sorted(specs))})')
    out = {}
    for name, spec in specs.items():
        if name not in values:
            if require_all:
                raise ParameterError(name, 'missing (no value and no default)')
            continue
        out[name] = spec.check(values[name])
    return out


# Parameters every rclpy node has, or that ROS tools set on any node.
STANDARD_PARAMETERS = ('use_sim_time', 'start_type_description_service')


def check_overrides(overrides, known: Sequence[str]) -> None:
    """
    Refuse overrides that name no parameter of the node.

    An override (``-p`` or a --params-file entry) with an unknown name is a ParameterError naming
    the nearest valid name, not a value silently ignored.
    """
    import difflib

    valid = list(known) + list(STANDARD_PARAMETERS)
    for name in sorted(overrides):
        if name in valid or name.startswith('qos_overrides.'):
            continue
        near = difflib.get_close_matches(name, valid, n=1, cutoff=0.5)
        raise ParameterError(
            name,
            'unknown parameter'
            + (f"; did you mean '{near[0]}'?" if near else f' (known: {", ".join(known)})'),
        )
