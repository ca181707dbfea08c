"""The SCARA robot model of the vsfuzzy project: constants, kinematics, dynamics, conversions.

Pure Python (numpy, PyYAML); no ROS import, so every package and every test can use it.
"""

from .dynamics import DynamicsParams, coriolis, dynamics_params, kinetic_energy, mass_matrix
from .kinematics import (
    IKResult,
    Unreachable,
    cartesian_velocity,
    forward_kinematics,
    inverse_kinematics,
    inverse_kinematics_array,
    jacobian,
    joint_velocities,
    radial_margin,
    singularity_distance,
)
from .model import InertiaTerm, JointSpec, ModelError, Payload, ScaraModel, load_model, model_from_dict

__all__ = [
    'DynamicsParams', 'IKResult', 'InertiaTerm', 'JointSpec', 'ModelError', 'Payload', 'ScaraModel',
    'Unreachable', 'cartesian_velocity', 'coriolis', 'dynamics_params', 'forward_kinematics',
    'inverse_kinematics', 'inverse_kinematics_array', 'jacobian', 'joint_velocities',
    'kinetic_energy', 'load_model', 'mass_matrix', 'model_from_dict', 'radial_margin',
    'singularity_distance',
]
