"""Energy at the current collector: traction chain, regenerative braking, auxiliaries.

The paper's energy (Eq. 11-13) is the traction work at the wheel, W_t = sum F_t ds. What the
substation meters see is

* drawn:        W_t / eta_t (the traction chain's losses: converter, motors, gearbox),
* regenerated:  r eta_b W_e, with W_e = sum min(F_b, F_e(v)) ds the work of the electric
  brake (F_e(v) its envelope, zero below the fade-out speed, where friction takes over) and
  r the receptivity of the supply (the share it absorbs: other trains, a reversible
  substation; 1 = all, 0 = none),
* auxiliary:    P_aux T (HVAC, lighting, compressors, drawn the whole running time),

and the net electrical energy drawn - regenerated + auxiliary. The auxiliaries are a
separate constant draw (regenerated power is not credited to them first), so the receptivity
applies to the whole regenerated energy. Forces are held over each sample as in
`metrics.traction_energy_j`; a braking force of one sample regenerates at the speed the
sample starts with. Defaults (a train file that gives nothing): lossless chain
(efficiencies 1, as TTOBench's loader reads a missing efficiency), electric brake down to
FADE_SPEED_MPS, no auxiliaries, receptivity 1 (docs/MODEL.md, "Energy at the meter").
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from metro_ato.errors import require

if TYPE_CHECKING:
    from metro_ato.model.envelope import ForceEnvelope

Vehicle = Any   # a model.vehicle.Vehicle (which imports this module)

FADE_SPEED_MPS = 5.0 / 3.6   # electric brake fade-out: a typical figure for VVVF EMUs
OBJECTIVES = ("traction", "net")


@dataclass(frozen=True)
class TractionChain:
    """The train's electrical side (see the module doc); `electric_brake` is the envelope of
    the regenerative brake, None: the whole braking envelope (above the fade-out speed)."""

    traction_efficiency: float = 1.0       # eta_t, wheel work / energy drawn
    regeneration_efficiency: float = 1.0   # eta_b, energy fed back / electric brake work
    fade_speed_mps: float = FADE_SPEED_MPS
    auxiliary_power_w: float = 0.0
    receptivity: float = 1.0
    electric_brake: "ForceEnvelope | None" = None

    def __post_init__(self) -> None:
        owner = "TractionChain"
        for name in ("traction_efficiency", "regeneration_efficiency"):
            value = getattr(self, name)
            require(math.isfinite(value) and 0.0 < value <= 1.0, name, value,
                    "an efficiency in (0, 1]", owner)
        require(math.isfinite(self.receptivity) and 0.0 <= self.receptivity <= 1.0,
                "receptivity", self.receptivity, "a share in [0, 1]", owner)
        require(math.isfinite(self.auxiliary_power_w) and self.auxiliary_power_w >= 0.0,
                "auxiliary_power_w", self.auxiliary_power_w, "a power >= 0 W", owner)
        require(math.isfinite(self.fade_speed_mps) and 0.0 <= self.fade_speed_mps <= 10.0,
                "fade_speed_mps", self.fade_speed_mps, "a speed in [0, 10] m/s", owner)

    @property
    def regeneration_credit(self) -> float:
        """r eta_b: the share of the electric brake's work the supply takes back."""
        return self.receptivity * self.regeneration_efficiency


def electric_brake_force_n(chain: TractionChain, braking: "ForceEnvelope",
                           speed_mps: ArrayLike) -> np.ndarray:
    """F_e(v): the electric brake's envelope, zero below the fade-out speed."""
    v = np.asarray(speed_mps, dtype=float)
    envelope = chain.electric_brake if chain.electric_brake is not None else braking
    force = np.minimum(np.asarray(envelope.force_n(v), dtype=float),
                       np.asarray(braking.force_n(v), dtype=float))
    return np.where(v >= chain.fade_speed_mps, force, 0.0)


@dataclass(frozen=True)
class ElectricalEnergy:
    """Energy at the current collector of one run or plan [J] (see the module doc)."""

    drawn_j: float
    regenerated_j: float
    auxiliary_j: float

    @property
    def net_j(self) -> float:
        return self.drawn_j - self.regenerated_j + self.auxiliary_j

    def kpis(self) -> dict[str, float]:
        """The KPI fields beside `energy_kJ` (the traction work)."""
        return {"electrical_drawn_kJ": self.drawn_j / 1e3,
                "regenerated_kJ": self.regenerated_j / 1e3,
                "auxiliary_kJ": self.auxiliary_j / 1e3,
                "net_electrical_kJ": self.net_j / 1e3}


def electrical_energy(chain: TractionChain, electric_brake_n: np.ndarray, s_m: ArrayLike,
                      traction_n: ArrayLike, braking_n: ArrayLike,
                      duration_s: float) -> ElectricalEnergy:
    """Drawn, regenerated and auxiliary energy of samples whose forces act over
    [s_j, s_j+1) (the last sample's are ignored, as in `traction_energy_j`); electric_brake_n
    is F_e at each sample's speed (`electric_brake_force_n`)."""
    ds = np.diff(np.asarray(s_m, dtype=float))
    trac = np.maximum(np.asarray(traction_n, dtype=float)[:-1], 0.0)
    brake = np.maximum(np.asarray(braking_n, dtype=float)[:-1], 0.0)
    electric = np.minimum(brake, np.asarray(electric_brake_n, dtype=float)[:-1])
    return ElectricalEnergy(
        drawn_j=float(np.sum(trac * ds)) / chain.traction_efficiency,
        regenerated_j=chain.regeneration_credit * float(np.sum(electric * ds)),
        auxiliary_j=chain.auxiliary_power_w * float(duration_s))


def vehicle_electrical_energy(vehicle: Vehicle, s_m: ArrayLike, v_mps: ArrayLike,
                              traction_n: ArrayLike, braking_n: ArrayLike,
                              duration_s: float) -> ElectricalEnergy:
    """`electrical_energy` of a run of `vehicle`."""
    chain = vehicle.electrical
    return electrical_energy(chain, electric_brake_force_n(chain, vehicle.braking, v_mps),
                             s_m, traction_n, braking_n, duration_s)


def with_supply(vehicle: Vehicle, receptivity: float | None = None,
                auxiliary_power_kw: float | None = None) -> Vehicle:
    """`vehicle` with the receptivity and the auxiliary power replaced (None: keep the train
    file's)."""
    chain = vehicle.electrical
    if receptivity is not None:
        chain = replace(chain, receptivity=float(receptivity))
    if auxiliary_power_kw is not None:
        chain = replace(chain, auxiliary_power_w=1e3 * float(auxiliary_power_kw))
    return replace(vehicle, electrical=chain)
