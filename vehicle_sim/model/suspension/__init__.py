"""Suspension super-elements (loop-closure kinematics per axle) and their surrogate fit.

``SUSPENSION_TYPES`` maps the YAML ``suspension.type`` name to its class;
``make_suspension(axle_section)`` builds one from a validated axle section
(``cfg['axles']['front']``).
"""
from .base import KinematicsError, SuspensionKinematics
from .double_wishbone import DoubleWishbone
from .macpherson import MacPhersonStrut
from .solid_axle import SolidAxle
from .trailing_arm import TrailingArm

SUSPENSION_TYPES = {cls.type_name: cls for cls in (MacPhersonStrut, DoubleWishbone, SolidAxle, TrailingArm)}


def make_suspension(axle_section):
    """Build the ``SuspensionKinematics`` of one axle from its (validated) config section."""
    name = axle_section['suspension']['type']
    try:
        cls = SUSPENSION_TYPES[name]
    except KeyError:
        raise ValueError(f'unknown suspension type {name!r}; known: {", ".join(sorted(SUSPENSION_TYPES))}') from None
    return cls(axle_section)


__all__ = ['SUSPENSION_TYPES', 'make_suspension', 'SuspensionKinematics', 'KinematicsError',
           'MacPhersonStrut', 'DoubleWishbone', 'SolidAxle', 'TrailingArm']
