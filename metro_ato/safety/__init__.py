"""Safety speed limits: EBI curve, warning limit and the resulting safety limit (Sec. 4.1)."""
from metro_ato.safety.limits import SafetyLimits, SpeedCurve, compute_safety_limits

__all__ = ["SafetyLimits", "SpeedCurve", "compute_safety_limits"]
