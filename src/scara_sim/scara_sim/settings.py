"""Parameters of the simulator (one list, descriptions and ranges) and the plant factory."""

from __future__ import annotations

import math
from typing import Any, Mapping

from scara_model import Payload, ScaraModel
from vsfuzzy_params import abbreviate, packaged_parameters, ParamSpec, validate

from .plant import FRAMES, ScaraPlant, SimConfig, TipForce, VELOCITY_MEASUREMENTS

__all__ = ['SPECS', 'RUNTIME_FIXED', 'default_parameters', 'build_plant', 'disturbance_from']

SPECS = (
    ParamSpec(
        'timing',
        'string',
        'lockstep: integrate sample k+1 only after the command answering '
        'sample k (deterministic); realtime: 200 Hz from the wall clock with a command watchdog',
        choices=('lockstep', 'realtime'),
        read_only=True,
    ),
    ParamSpec('sub_steps', 'int', 'RK4 sub-steps per sample', lo=1, hi=1000),
    ParamSpec('payload_mass', 'double', 'Payload mass Mp [kg]', lo=0.0, hi=50.0),
    ParamSpec(
        'payload_inertia', 'double', 'Payload moment of inertia Ip [kg m^2]', lo=0.0, hi=5.0
    ),
    ParamSpec(
        'initial_position',
        'double_array',
        'Initial joint angles, at rest [rad]',
        lo=-7.0,
        hi=7.0,
        length=2,
    ),
    ParamSpec('quantise', 'bool', 'Report positions in whole resolver counts'),
    ParamSpec(
        'velocity_measurement',
        'string',
        'Reported velocity: difference of reported positions '
        'over T (a counter board), or the true velocity',
        choices=VELOCITY_MEASUREMENTS,
    ),
    ParamSpec('coulomb_friction', 'bool', 'Coulomb friction and stiction on'),
    ParamSpec('viscous_friction', 'bool', 'Viscous friction on'),
    ParamSpec(
        'friction_scale.coulomb',
        'double',
        "Coulomb / stiction levels as a multiple of the model's "
        '(robustness studies: the tuner runs 0.7 and 1.3)',
        lo=0.0,
        hi=100.0,
        lo_exclusive=True,
    ),
    ParamSpec(
        'friction_scale.viscous',
        'double',
        "Viscous coefficients as a multiple of the model's",
        lo=0.0,
        hi=100.0,
        lo_exclusive=True,
    ),
    ParamSpec(
        'duration',
        'double',
        'Simulated time to run, then exit 0 [s]; 0 runs until stopped',
        lo=0.0,
        hi=1e6,
    ),
    ParamSpec(
        'startup_timeout',
        'double',
        'Wall time to wait for the controller (and planner) to appear [s]',
        lo=0.0,
        hi=3600.0,
        lo_exclusive=True,
    ),
    ParamSpec(
        'command_timeout',
        'double',
        'Lockstep: wall time without the command for the current '
        'sample before the run ends with an error [s]',
        lo=0.0,
        hi=3600.0,
        lo_exclusive=True,
    ),
    ParamSpec(
        'republish_timeout',
        'double',
        'Lockstep: wall time after which the current sample is '
        'published again when its command has not come (a message lost on a lossy link; the '
        'controller answers a repeated sample with the same command) [s]; 0 = never',
        lo=0.0,
        hi=60.0,
    ),
    ParamSpec(
        'min_clock_subscribers',
        'int',
        'Lockstep: /clock subscribers matched before the first sample (the planner)',
        lo=0,
        hi=100,
    ),
    ParamSpec(
        'min_state_subscribers',
        'int',
        'Lockstep: joint_states subscribers matched before '
        'the first sample (the controller; 2 with a recorder)',
        lo=1,
        hi=100,
    ),
    ParamSpec(
        'autostart',
        'bool',
        'Lockstep: start at sample 0 by itself once connected; false = also wait for ~/start '
        '(std_srvs/Trigger), which a runner calls once every node of the run has matched the '
        'others',
    ),
    ParamSpec(
        'start_delay',
        'double',
        'Lockstep: wall time to wait once everybody is connected [s]',
        lo=0.0,
        hi=60.0,
    ),
    ParamSpec(
        'max_rate',
        'double',
        'Lockstep: at most this many times real time (0 = as fast as the graph answers; 1 lets '
        'a person watch the live view); the results are the same at any rate',
        lo=0.0,
        hi=1000.0,
    ),
    ParamSpec(
        'watchdog_samples',
        'int',
        'Realtime: a command answering a sample (by its header stamp) more than this many '
        'samples before the newest is stale, and a sample without a fresh command runs with '
        'zero torque',
        lo=1,
        hi=1000,
    ),
    ParamSpec(
        'progress_interval',
        'double',
        'Wall time between progress log lines [s]; 0 = none',
        lo=0.0,
        hi=3600.0,
    ),
    ParamSpec(
        'disturbance.force',
        'double_array',
        'Tip force from parameters [N] (scheduled at start; '
        'at runtime publish on the disturbance topic)',
        lo=-1e4,
        hi=1e4,
        length=2,
        read_only=True,
    ),
    ParamSpec(
        'disturbance.frame', 'string', 'Frame of disturbance.force', choices=FRAMES, read_only=True
    ),
    ParamSpec(
        'disturbance.start', 'double', 'Start of the tip force [s]', lo=0.0, hi=1e6, read_only=True
    ),
    ParamSpec(
        'disturbance.duration',
        'double',
        'Duration of the tip force [s]; 0 = none',
        lo=0.0,
        hi=1e6,
        read_only=True,
    ),
)

RUNTIME_FIXED = frozenset({'timing'})
SPEC = {s.name: s for s in SPECS}
DISTURBANCE_FRAMES = {0: 'base', 1: 'link'}  # vsfuzzy_msgs/TipDisturbance FRAME_BASE, FRAME_LINK
MAX_TIP_FORCE = SPEC['disturbance.force'].hi  # N, per component: the same limit as the parameter
MAX_DISTURBANCE_DURATION = SPEC['disturbance.duration'].hi


def check_disturbance(force: TipForce) -> TipForce:
    """Return the force, or raise ValueError when it is beyond what the sim accepts."""
    if max(abs(force.fx), abs(force.fy)) > MAX_TIP_FORCE:
        raise ValueError(
            f'tip force ({force.fx:.6g}, {force.fy:.6g}) N is beyond +-{MAX_TIP_FORCE:g} N per '
            'component'
        )
    if force.duration > MAX_DISTURBANCE_DURATION:
        raise ValueError(
            f'duration {force.duration:.6g} s is beyond {MAX_DISTURBANCE_DURATION:g} s'
        )
    return force


def check_reset(
    model: ScaraModel, pose, mass: float, inertia: float
) -> tuple[list[float], Payload]:
    """
    Return a reset's pose and payload, checked.

    The pose within the joint limits, the payload within the payload parameters' ranges.
    """
    if len(pose) != 2 or not all(math.isfinite(v) for v in pose):
        raise ValueError(f'position must be two finite angles, got {abbreviate(pose)}')
    for j, (v, (lo, hi)) in enumerate(zip(pose, (jt.position_limits for jt in model.joints))):
        if not lo <= v <= hi:
            raise ValueError(
                f'{model.joint_names[j]} at {v:.6g} rad is outside its limits [{lo:.4g}, '
                f'{hi:.4g}] rad'
            )
    for name, v in (('payload_mass', mass), ('payload_inertia', inertia)):
        spec = SPEC[name]
        if not (math.isfinite(v) and spec.lo <= v <= spec.hi):
            raise ValueError(
                f'{name} {v:.6g} is outside {spec.range_text()} (the parameter range)'
            )
    return [float(v) for v in pose], Payload(mass, inertia)


def default_parameters() -> dict:
    return packaged_parameters('scara_sim', 'sim.yaml')


def sim_config(values: Mapping[str, Any]) -> SimConfig:
    return SimConfig(
        sub_steps=values['sub_steps'],
        quantise=values['quantise'],
        velocity_measurement=values['velocity_measurement'],
        coulomb=values['coulomb_friction'],
        viscous=values['viscous_friction'],
        coulomb_scale=values['friction_scale.coulomb'],
        viscous_scale=values['friction_scale.viscous'],
    )


def disturbance_from(values: Mapping[str, Any]) -> TipForce | None:
    if values['disturbance.duration'] <= 0.0:
        return None
    fx, fy = values['disturbance.force']
    return check_disturbance(
        TipForce(
            values['disturbance.start'],
            values['disturbance.duration'],
            fx,
            fy,
            values['disturbance.frame'],
        )
    )


def build_plant(values: Mapping[str, Any], model: ScaraModel) -> ScaraPlant:
    """Return a plant from parameter values (validated here, defaults filled in)."""
    values = validate(SPECS, {**default_parameters(), **values})
    plant = ScaraPlant(
        model,
        Payload(values['payload_mass'], values['payload_inertia']),
        sim_config(values),
        values['initial_position'],
    )
    force = disturbance_from(values)
    if force is not None:
        plant.add_disturbance(force)
    return plant
