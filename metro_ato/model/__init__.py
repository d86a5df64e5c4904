"""Train and line model (paper Sec. 2, Eq. 1-8), SI units throughout."""
from metro_ato.model.envelope import (
    ForceEnvelope,
    PiecewisePolynomialEnvelope,
    PowerLimitedEnvelope,
    TabulatedEnvelope,
)
from metro_ato.model.line import CurveSection, Line, PiecewiseConstant, Station, Tunnel
from metro_ato.model.vehicle import DavisResistance, EmergencyBrake, Vehicle

__all__ = [
    "CurveSection", "DavisResistance", "EmergencyBrake", "ForceEnvelope", "Line",
    "PiecewiseConstant", "PiecewisePolynomialEnvelope", "PowerLimitedEnvelope", "Station",
    "TabulatedEnvelope", "Tunnel", "Vehicle",
]
