"""Speed tracking control (paper Sec. 5, 6.4-6.5): PID, STSMC, ATSMC, ATSMC+DOB behind one
protocol, the closed loop and its KPIs (Table 9), and references to track."""
from metro_ato.control.base import (
    STATUS_INVALID_INPUT,
    STATUS_OK,
    STATUS_SATURATED,
    Command,
    Controller,
    ReferenceTable,
)
from metro_ato.control.closed_loop import TrackingResult, run_closed_loop
from metro_ato.control.dob import DisturbanceObserver, DisturbanceObserverParams
from metro_ato.control.pid import PIDController, PIDParams
from metro_ato.control.reference import CoastReferenceParams, coast_reference, profile_energy_j
from metro_ato.control.registry import CONTROLLERS, make_controller
from metro_ato.control.smc import TerminalSlidingModeController, TerminalSlidingModeParams

__all__ = [
    "CONTROLLERS", "Command", "CoastReferenceParams", "Controller", "DisturbanceObserver",
    "DisturbanceObserverParams", "PIDController", "PIDParams", "ReferenceTable",
    "STATUS_INVALID_INPUT", "STATUS_OK", "STATUS_SATURATED", "TerminalSlidingModeController",
    "TerminalSlidingModeParams", "TrackingResult", "coast_reference", "make_controller",
    "profile_energy_j", "run_closed_loop",
]
