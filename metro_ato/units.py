"""Unit conversions, used only at the edges (loaders, CLIs, reports). The core is SI."""

KMH_PER_MPS = 3.6
GRAVITY_MPS2 = 9.81


def kmh_to_mps(speed_kmh: float) -> float:
    """km/h to m/s."""
    return speed_kmh / KMH_PER_MPS


def mps_to_kmh(speed_mps: float) -> float:
    """m/s to km/h."""
    return speed_mps * KMH_PER_MPS


def j_to_kwh(energy_j: float) -> float:
    """J to kWh."""
    return energy_j / 3.6e6
