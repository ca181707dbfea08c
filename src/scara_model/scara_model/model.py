"""
The robot's constants: loaded from one YAML file into a typed, validated, immutable object.

Every other package reads the robot from here (``load_model()``), so a constant is changed in one
place.  Units are SI throughout.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from pathlib import Path
from typing import Any, Mapping

from vsfuzzy_params import read_data_file

__all__ = [
    'DEFAULT_MODEL_FILE',
    'InertiaTerm',
    'JointSpec',
    'ModelError',
    'Payload',
    'ScaraModel',
    'load_model',
]


def saturate(value: float, limit: float) -> float:
    """
    Clip ``value`` to [-limit, limit]; NaN gives 0.

    The one saturation of the project (controller outputs, drive volts, DAC values, the plant's
    motor torques): no input whatever makes a non-finite or out-of-range output.
    """
    if value > limit:
        return limit
    if value < -limit:
        return -limit
    return value if value == value else 0.0


class ModelError(ValueError):
    """The model file is missing a key or holds a value that makes no physical sense."""


@dataclass(frozen=True)
class Payload:
    """A payload carried at the tip: mass Mp [kg] and moment of inertia Ip [kg m^2]."""

    mass: float = 0.0
    inertia: float = 0.0

    def __post_init__(self) -> None:
        for key in ('mass', 'inertia'):
            value = getattr(self, key)
            if not math.isfinite(value) or value < 0.0:
                raise ModelError(f'payload {key} must be finite and >= 0, got {value!r}')


@dataclass(frozen=True)
class InertiaTerm:
    """p = base + per_payload_mass * Mp + payload_inertia * Ip  (the paper's p1, p2, p3)."""

    base: float
    per_payload_mass: float
    payload_inertia: float

    def value(self, payload: Payload) -> float:
        return (
            self.base
            + self.per_payload_mass * payload.mass
            + self.payload_inertia * payload.inertia
        )


@dataclass(frozen=True)
class JointSpec:
    """One joint's motor, friction and sensor constants."""

    name: str
    torque_limit: float  # N m, symmetric
    speed_limit: float  # rad/s, symmetric
    viscous_friction: float  # N m s/rad
    coulomb_friction: float  # N m (also the stiction level T_i)
    counts_per_rev: int  # resolver counts per revolution
    position_limits: tuple[float, float]  # rad

    @property
    def radians_per_count(self) -> float:
        return 2.0 * math.pi / self.counts_per_rev


@dataclass(frozen=True)
class ScaraModel:
    """
    The planar 2-DOF SCARA: geometry, inertia, friction, drives and sensors.

    Kinematics and dynamics are methods of :mod:`scara_model.kinematics` and
    :mod:`scara_model.dynamics`, taking this object; they are re-exported as methods here for
    convenience.
    """

    name: str
    sample_time: float
    a1: float
    a2: float
    p1: InertiaTerm
    p2: InertiaTerm
    p3: InertiaTerm
    joints: tuple[JointSpec, JointSpec]
    volts_full_scale: float
    payloads: Mapping[str, Payload] = field(default_factory=dict)
    sources: Mapping[str, str] = field(default_factory=dict, compare=False)

    # ---- convenience views -------------------------------------------------------------------
    @property
    def joint_names(self) -> tuple[str, str]:
        return (self.joints[0].name, self.joints[1].name)

    @property
    def torque_limits(self) -> tuple[float, float]:
        return (self.joints[0].torque_limit, self.joints[1].torque_limit)

    @property
    def speed_limits(self) -> tuple[float, float]:
        return (self.joints[0].speed_limit, self.joints[1].speed_limit)

    @property
    def coulomb_friction(self) -> tuple[float, float]:
        return (self.joints[0].coulomb_friction, self.joints[1].coulomb_friction)

    @property
    def viscous_friction(self) -> tuple[float, float]:
        return (self.joints[0].viscous_friction, self.joints[1].viscous_friction)

    def payload(self, name: str) -> Payload:
        """Return a named payload of the model file ('none', 'paper')."""
        try:
            return self.payloads[name]
        except KeyError:
            raise ModelError(
                f"unknown payload '{name}'; the model defines: {', '.join(sorted(self.payloads))}"
            ) from None

    def inertia_terms(self, payload: Payload = Payload()) -> tuple[float, float, float]:
        """(p1, p2, p3) [kg m^2] for a payload."""
        return (self.p1.value(payload), self.p2.value(payload), self.p3.value(payload))

    # ---- resolver and drive conversions -----------------------------------------------------
    def counts_to_radians(self, joint: int, counts: int | float) -> float:
        """Convert resolver counts to a joint angle [rad] (the bridge adds offset and sign)."""
        return counts * self.joints[joint].radians_per_count

    def radians_to_counts(self, joint: int, radians: float) -> int:
        """Convert a joint angle [rad] to the nearest resolver count."""
        return int(round(radians / self.joints[joint].radians_per_count))

    def quantise(self, joint: int, radians: float) -> float:
        """
        Return the angle the resolver reports for a true angle.

        The count it lies in (floor), in rad.

        A quadrature counter holds the last edge it saw, so the reading is the true angle rounded
        towards -inf to a whole count.
        """
        step = self.joints[joint].radians_per_count
        return math.floor(radians / step) * step

    def volts_per_newton_metre(self, joint: int) -> float:
        """Drive gain: full scale volts over the motor's maximum torque [V / (N m)]."""
        return self.volts_full_scale / self.joints[joint].torque_limit

    def torque_to_volts(self, joint: int, torque: float) -> float:
        """Torque command [N m] to drive input [V], clamped to the +-full-scale range."""
        return saturate(torque * self.volts_per_newton_metre(joint), self.volts_full_scale)

    def volts_to_torque(self, joint: int, volts: float) -> float:
        """Drive input [V] to the torque the motor produces [N m]."""
        return saturate(volts, self.volts_full_scale) / self.volts_per_newton_metre(joint)

    def saturate_torque(self, joint: int, torque: float) -> float:
        """Clamp a torque [N m] to the motor's limit (NaN gives 0)."""
        return saturate(torque, self.joints[joint].torque_limit)


# ---- loading ----------------------------------------------------------------------------------

DEFAULT_MODEL_FILE = 'scara.yaml'
MAX_MODEL_FILE_BYTES = 256 << 10  # a robot model is a few KiB; refused larger, before parsing


def _get(mapping: Mapping[str, Any], key: str, where: str) -> Any:
    if not isinstance(mapping, Mapping):
        raise ModelError(f"'{where}' must be a mapping, got {type(mapping).__name__}")
    if key not in mapping:
        raise ModelError(f"missing key '{where}.{key}'" if where else f"missing key '{key}'")
    return mapping[key]


def _number(
    mapping: Mapping[str, Any],
    key: str,
    where: str,
    *,
    positive: bool = True,
    allow_zero: bool = False,
) -> float:
    raw = _get(mapping, key, where)
    if isinstance(raw, Mapping):
        raw = _get(raw, 'value', f'{where}.{key}')
    if isinstance(raw, bool) or not isinstance(raw, (int, float)):
        raise ModelError(f"'{where}.{key}' must be a number, got {raw!r}")
    value = float(raw)
    if not math.isfinite(value):
        raise ModelError(f"'{where}.{key}' must be finite, got {raw!r}")
    if positive and (value < 0.0 or (value == 0.0 and not allow_zero)):
        raise ModelError(f"'{where}.{key}' must be {'>= 0' if allow_zero else '> 0'}, got {value}")
    return value


def _source(mapping: Mapping[str, Any], key: str) -> str:
    entry = mapping.get(key)
    return str(entry.get('source', '')) if isinstance(entry, Mapping) else ''


def _inertia(data: Mapping[str, Any], key: str) -> InertiaTerm:
    where = f'inertia.{key}'
    entry = _get(_get(data, 'inertia', ''), key, 'inertia')
    return InertiaTerm(
        base=_number(entry, 'base', where),
        per_payload_mass=_number(entry, 'per_payload_mass', where, allow_zero=True),
        payload_inertia=_number(entry, 'payload_inertia', where, allow_zero=True),
    )


def _joint(entry: Mapping[str, Any], index: int) -> JointSpec:
    where = f'joints[{index}]'
    name = _get(entry, 'name', where)
    if not isinstance(name, str) or not name:
        raise ModelError(f"'{where}.name' must be a non-empty string")
    counts = _number(entry, 'counts_per_rev', where)
    if counts != int(counts):
        raise ModelError(f"'{where}.counts_per_rev' must be a whole number, got {counts}")
    limits_raw = _get(entry, 'position_limits', where)
    limits_raw = limits_raw.get('value') if isinstance(limits_raw, Mapping) else limits_raw
    if (
        not isinstance(limits_raw, (list, tuple))
        or len(limits_raw) != 2
        or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in limits_raw)
        or not limits_raw[0] < limits_raw[1]
    ):
        raise ModelError(f"'{where}.position_limits' must be [lower, upper] with lower < upper")
    return JointSpec(
        name=name,
        torque_limit=_number(entry, 'torque_limit', where),
        speed_limit=_number(entry, 'speed_limit', where),
        viscous_friction=_number(entry, 'viscous_friction', where, allow_zero=True),
        coulomb_friction=_number(entry, 'coulomb_friction', where, allow_zero=True),
        counts_per_rev=int(counts),
        position_limits=(float(limits_raw[0]), float(limits_raw[1])),
    )


def model_from_dict(data: Mapping[str, Any]) -> ScaraModel:
    """Build and validate a model from the parsed YAML mapping (see ``data/scara.yaml``)."""
    if not isinstance(data, Mapping):
        raise ModelError('the model file must hold a mapping at the top level')
    links = _get(data, 'links', '')
    joints_raw = _get(data, 'joints', '')
    if not isinstance(joints_raw, list) or len(joints_raw) != 2:
        raise ModelError("'joints' must list exactly two joints (base, upper)")
    joints = (_joint(joints_raw[0], 0), _joint(joints_raw[1], 1))
    if joints[0].name == joints[1].name:
        raise ModelError(f"joint names must differ, both are '{joints[0].name}'")
    payloads = {}
    for name, entry in (data.get('payloads') or {}).items():
        payloads[str(name)] = Payload(
            mass=_number(entry, 'mass', f'payloads.{name}', allow_zero=True),
            inertia=_number(entry, 'inertia', f'payloads.{name}', allow_zero=True),
        )
    sources = {key: _source(links, key) for key in ('a1', 'a2')}
    sources['sample_time'] = _source(data, 'sample_time')
    return ScaraModel(
        name=str(data.get('name', 'scara')),
        sample_time=_number(data, 'sample_time', ''),
        a1=_number(links, 'a1', 'links'),
        a2=_number(links, 'a2', 'links'),
        p1=_inertia(data, 'p1'),
        p2=_inertia(data, 'p2'),
        p3=_inertia(data, 'p3'),
        joints=joints,
        volts_full_scale=_number(_get(data, 'drive', ''), 'volts_full_scale', 'drive'),
        payloads=payloads,
        sources=sources,
    )


def load_model(path: str | Path | None = None) -> ScaraModel:
    """Load the robot model: the packaged ``scara.yaml`` by default, or a file of the same form."""
    data, origin = read_data_file(
        path,
        package='scara_model',
        name=DEFAULT_MODEL_FILE,
        limit=MAX_MODEL_FILE_BYTES,
        error=ModelError,
        what='model file',
    )
    try:
        return model_from_dict(data)
    except ModelError as exc:
        raise ModelError(f'{origin}: {exc}') from exc
