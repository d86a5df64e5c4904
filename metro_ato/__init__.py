"""metro_ato: Automatic Train Operation for metros.

Implements Wang et al., "Energy-Efficient Speed Profile Optimization and Sliding Mode Speed
Tracking for Metros", Energies 2020, 13(22), 6093. The core (model, safety, sim, metrics) is
pure Python + numpy and never imports rclpy; file formats live in `metro_ato.io`.
BUILD says whether the hot modules (the closed loop, the planners' driving law) run compiled
(`metro_ato._compiled`).
"""
from metro_ato._compiled import activate as _activate

__version__ = "0.1.0"
BUILD = _activate()
