"""Speed-profile planning (paper Sec. 3-4, 6.1-6.3): the coast-mode profile model, RR-ABC and
its baselines (ABC, GA, cruising mode) and the exact optimum, behind `plan(...)`."""
from metro_ato.planning.api import METHODS, PlanResult, plan
from metro_ato.planning.optimal import EnergyTimeCurve, energy_time_curve
from metro_ato.planning.problem import Penalties, PlanningProblem

__all__ = ["METHODS", "EnergyTimeCurve", "PlanResult", "Penalties", "PlanningProblem",
           "energy_time_curve", "plan"]
