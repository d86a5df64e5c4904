"""The delayed train plant the tracking controllers drive (paper Sec. 5.1, Eq. 27-31)."""
from metro_ato.plant.actuator import DelayLine, lag_factor
from metro_ato.plant.atp import AtpEvent, AtpTables
from metro_ato.plant.train_plant import PlantParams, TrainPlant, TrainState

__all__ = ["AtpEvent", "AtpTables", "DelayLine", "PlantParams", "TrainPlant", "TrainState", "lag_factor"]
