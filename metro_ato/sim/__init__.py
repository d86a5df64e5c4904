"""Driving simulation (paper Sec. 3.1): mode sequences in time, the fastest run in distance."""
from metro_ato.sim.flat_out import SpeedCeiling, flat_out_run, minimum_running_time_s, speed_ceiling
from metro_ato.sim.modes import Mode, Phase, Run, simulate_phases

__all__ = ["Mode", "Phase", "Run", "SpeedCeiling", "flat_out_run", "minimum_running_time_s",
           "simulate_phases", "speed_ceiling"]
