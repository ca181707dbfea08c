"""The emulated arm's command-line options, shared by both emulators (payload, initial pose)."""

from __future__ import annotations

from vsfuzzy_params.cli import number

__all__ = ['add_arm_options']


def add_arm_options(parser) -> None:
    """Add the emulated arm's options (payload, initial pose) to an argparse parser."""
    parser.add_argument(
        '--payload-mass', type=number(0.0, 50.0), default=0.0, help='kg, in [0, 50]'
    )
    parser.add_argument(
        '--payload-inertia', type=number(0.0, 5.0), default=0.0, help='kg m^2, in [0, 5]'
    )
    parser.add_argument(
        '--initial',
        type=number(-7.0, 7.0),
        nargs=2,
        default=(0.0, 0.0),
        metavar=('THETA1', 'THETA2'),
        help='initial joint angles [rad], in [-7, 7]',
    )
