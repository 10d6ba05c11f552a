"""Spring elements: kinematics (length, turn angle) kept apart from constitutive laws."""

from .kinematics import bar_length, bar_length_derivatives, turn_angle, turn_angle_derivatives
from .laws import (
    Exponential,
    ExponentialDerivative,
    Law,
    Linear,
    Polynomial,
    PolynomialDerivative,
    Saturating,
    SaturatingDerivative,
)
from .springs import ElementValues, SpringTerm, element_dofs

__all__ = [
    "ElementValues",
    "Exponential",
    "ExponentialDerivative",
    "Law",
    "Linear",
    "Polynomial",
    "PolynomialDerivative",
    "Saturating",
    "SaturatingDerivative",
    "SpringTerm",
    "bar_length",
    "bar_length_derivatives",
    "element_dofs",
    "turn_angle",
    "turn_angle_derivatives",
]
