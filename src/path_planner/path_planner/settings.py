"""Parameters of the planner (one list, descriptions and ranges) and the plan factory."""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np
from scara_model import ScaraModel
from vsfuzzy_params import packaged_parameters, ParamSpec, validate

from .trajectory import (
    PathError,
    plan_cartesian,
    plan_joint_moves,
    preset_vertices,
    PRESETS,
    Reference,
    regular_polygon,
    Timing,
)

__all__ = ['SPECS', 'PATH_TYPES', 'default_parameters', 'plan_from_parameters']

PATH_TYPES = tuple(PRESETS) + ('polygon', 'vertices', 'joint')

SPECS = (
    ParamSpec(
        'path',
        'string',
        'Path: a preset polygon, a regular polygon, a vertex list, or a joint-space move',
        choices=PATH_TYPES,
    ),
    ParamSpec('centre', 'double_array', 'Centre of a polygon [m]', lo=-1.0, hi=1.0, length=2),
    ParamSpec('rotation', 'double', 'Rotation of a polygon [rad]', lo=-7.0, hi=7.0),
    ParamSpec('sides', 'int', 'Sides of path=polygon', lo=3, hi=1000),
    ParamSpec('side_length', 'double', "Side length [m]; 0 = the preset's", lo=0.0, hi=2.0),
    ParamSpec(
        'circumradius',
        'double',
        'Circumradius of path=polygon [m], instead of side_length',
        lo=0.0,
        hi=2.0,
    ),
    ParamSpec(
        'vertices', 'double_array', 'path=vertices: x0, y0, x1, y1, ... [m]', lo=-2.0, hi=2.0
    ),
    ParamSpec('closed', 'bool', 'Return to the first vertex'),
    ParamSpec('repeat', 'int', 'Times round the path', lo=1, hi=10000),
    ParamSpec('v_max', 'double', 'LSPB cruise speed [m/s]', lo=0.0, hi=10.0, lo_exclusive=True),
    ParamSpec(
        'accel_fraction',
        'double',
        "Fraction of each side's length spent accelerating",
        lo=0.0,
        hi=1.0,
        lo_exclusive=True,
    ),
    ParamSpec(
        'decel_fraction',
        'double',
        "Fraction of each side's length spent decelerating",
        lo=0.0,
        hi=1.0,
        lo_exclusive=True,
    ),
    ParamSpec('dwell', 'double', 'Dwell at each vertex [s]', lo=0.0, hi=3600.0),
    ParamSpec('end_hold', 'double', 'Hold of the last pose at the end [s]', lo=0.0, hi=3600.0),
    ParamSpec('elbow', 'int', 'Elbow branch: +1 (sin theta2 >= 0) or -1', lo=-1, hi=1),
    ParamSpec(
        'singularity_margin',
        'double',
        'Minimum distance from the singular workspace boundary [m]',
        lo=0.0,
        hi=0.5,
    ),
    ParamSpec(
        'speed_fraction',
        'double',
        "Fraction of the motors' speed limits the path may use",
        lo=0.0,
        hi=1.0,
        lo_exclusive=True,
    ),
    ParamSpec(
        'start_from_joint_states',
        'bool',
        "Plan from the arm's pose: a straight move to the first vertex when it is elsewhere",
        read_only=True,
    ),
    ParamSpec(
        'joint.start', 'double_array', 'path=joint: start pose [rad]', lo=-7.0, hi=7.0, length=2
    ),
    ParamSpec(
        'joint.goal', 'double_array', 'path=joint: goal pose [rad]', lo=-7.0, hi=7.0, length=2
    ),
    ParamSpec(
        'joint.move_time',
        'double',
        'path=joint: duration of the move [s]',
        lo=0.0,
        hi=3600.0,
        lo_exclusive=True,
    ),
    ParamSpec('joint.hold', 'double', 'path=joint: hold after the move [s]', lo=0.0, hi=3600.0),
    ParamSpec(
        'timing',
        'string',
        'lockstep: one reference per /clock tick with its stamp; realtime: '
        '200 Hz on the wall clock',
        choices=('lockstep', 'realtime'),
        read_only=True,
    ),
    ParamSpec(
        'lookahead',
        'double',
        'Realtime: how far ahead of its time each reference is published (and stamped) [s]',
        lo=0.0,
        hi=1.0,
        read_only=True,
    ),
    ParamSpec(
        'min_reference_subscribers',
        'int',
        'Lockstep: joint_reference subscribers (the controller; '
        '2 with a recorder) to wait for before following /clock, so no reference goes unrecorded',
        lo=1,
        hi=100,
    ),
    ParamSpec(
        'autostart', 'bool', 'Start streaming at once (else wait for ~/start)', read_only=True
    ),
    ParamSpec('exit_when_done', 'bool', 'Exit with code 0 after the last sample'),
)


def default_parameters() -> dict:
    return packaged_parameters('path_planner', 'planner.yaml')


def plan_from_parameters(
    values: Mapping[str, Any], model: ScaraModel, start_xy=None, start_theta=None
) -> Reference:
    """
    Plan (and validate) the path the parameters describe; PathError when it cannot run.

    ``start_xy`` / ``start_theta``: where the arm is (for start_from_joint_states).
    """
    v = validate(SPECS, {**default_parameters(), **values})
    kind = v['path']
    T = model.sample_time
    if kind == 'joint':
        start = start_theta if start_theta is not None else v['joint.start']
        return plan_joint_moves(
            model,
            start,
            [(v['joint.goal'], v['joint.move_time'], v['joint.hold'])],
            T,
            name='joint',
            speed_fraction=v['speed_fraction'],
        )
    if v['elbow'] == 0:
        raise PathError('geometry', "parameter 'elbow' must be +1 or -1")
    if kind in PRESETS:
        scale = v['side_length'] / PRESETS[kind]['side_length'] if v['side_length'] > 0 else 1.0
        vertices = preset_vertices(kind, v['centre'], v['rotation'], scale)
    elif kind == 'polygon':
        if v['side_length'] > 0:
            vertices = regular_polygon(
                v['sides'], v['centre'], side_length=v['side_length'], rotation=v['rotation']
            )
        else:
            vertices = regular_polygon(
                v['sides'],
                v['centre'],
                circumradius=v['circumradius'] or None,
                rotation=v['rotation'],
            )
    else:
        flat = v['vertices']
        if len(flat) < 4 or len(flat) % 2:
            raise PathError(
                'geometry',
                "parameter 'vertices' needs x0, y0, x1, y1, ... (an even "
                f'count of at least 4 numbers), got {len(flat)}',
            )
        vertices = np.asarray(flat, dtype=float).reshape(-1, 2)
    timing = Timing(
        v['v_max'], v['accel_fraction'], v['decel_fraction'], v['dwell'], v['end_hold'], T
    )
    return plan_cartesian(
        model,
        vertices,
        timing,
        closed=v['closed'],
        elbow=v['elbow'],
        repeat=v['repeat'],
        start=start_xy,
        name=kind,
        singularity_margin=v['singularity_margin'],
        speed_fraction=v['speed_fraction'],
    )
