"""
The SCARA robot model of the vsfuzzy project: constants, kinematics, dynamics, conversions.

Pure Python (numpy, PyYAML); no ROS import, so every package and every test can use it.
"""

from .dynamics import (
    coriolis,
    dynamics_params,
    DynamicsParams,
    inverse_dynamics,
    kinetic_energy,
    mass_matrix,
    mid_sample_inverse_dynamics,
    mid_sample_torque,
    rigid_body_terms,
)
from .interval import interval_torque, IntervalNodes, quadrature_nodes
from .kinematics import (
    cartesian_velocity,
    forward_kinematics,
    IKResult,
    inverse_kinematics,
    inverse_kinematics_array,
    jacobian,
    jacobian_entries,
    joint_accelerations,
    joint_velocities,
    radial_margin,
    singularity_distance,
    Unreachable,
)
from .model import (
    InertiaTerm,
    JointSpec,
    load_model,
    model_from_dict,
    ModelError,
    Payload,
    saturate,
    ScaraModel,
)
from .regressor import (
    dynamics_from_parameters,
    momentum_regressor,
    nominal_parameters,
    PARAMETERS,
    power_regressor,
    regressor,
)

__all__ = [
    'DynamicsParams',
    'IKResult',
    'IntervalNodes',
    'InertiaTerm',
    'JointSpec',
    'ModelError',
    'PARAMETERS',
    'Payload',
    'ScaraModel',
    'Unreachable',
    'cartesian_velocity',
    'coriolis',
    'dynamics_from_parameters',
    'dynamics_params',
    'forward_kinematics',
    'inverse_kinematics',
    'inverse_kinematics_array',
    'jacobian',
    'jacobian_entries',
    'joint_accelerations',
    'joint_velocities',
    'interval_torque',
    'quadrature_nodes',
    'inverse_dynamics',
    'kinetic_energy',
    'mid_sample_inverse_dynamics',
    'mid_sample_torque',
    'load_model',
    'mass_matrix',
    'momentum_regressor',
    'nominal_parameters',
    'power_regressor',
    'model_from_dict',
    'radial_margin',
    'regressor',
    'rigid_body_terms',
    'saturate',
    'singularity_distance',
]
