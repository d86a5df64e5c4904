"""Injected link faults (message loss and delay spikes) and the command watchdog's timing.

Faults are decided by the receiver, per message, in simulated time, from a seeded generator:
in a 10 ms loop a message that arrives after its step is as good as lost for that step, so a
delay spike of `spike_s` is a burst of messages that miss their step. The receiver then does
what it would do on a real lossy link: the plant holds the last command (zero-order hold),
the controller answers with its last measurement (which ages). Seeded, so a faulty lockstep
run is as repeatable as a clean one. Real silence (a dead controller) is caught by the
plant's wall-clock command timeout instead (plant_node).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from metro_ato.errors import require


@dataclass(frozen=True)
class LinkFaults:
    """The faults injected on one link: loss rate, spike rate and spike length."""
    drop_rate: float = 0.0     # probability that a message is lost
    spike_rate: float = 0.0    # probability per message that a delay spike starts
    spike_s: float = 0.0       # duration of a delay spike [s]: its messages miss their step

    def __post_init__(self) -> None:
        for name in ("drop_rate", "spike_rate"):
            value = getattr(self, name)
            require(math.isfinite(value) and 0.0 <= value < 1.0, name, value,
                    "a probability in [0, 1)", "LinkFaults")
        require(math.isfinite(self.spike_s) and self.spike_s >= 0, "spike_s", self.spike_s,
                "a duration >= 0 s", "LinkFaults")

    @property
    def active(self) -> bool:
        return self.drop_rate > 0 or (self.spike_rate > 0 and self.spike_s > 0)


class LinkFaultInjector:
    """Decides, message by message, whether it reaches its step; counts what it dropped."""

    def __init__(self, faults: LinkFaults, dt_s: float, seed: int) -> None:
        self.faults = faults
        self._rng = np.random.default_rng(seed)
        self._spike_steps = max(1, int(round(faults.spike_s / dt_s))) if faults.spike_s else 0
        self._spike_left = 0
        self.delivered = self.lost = self.spikes = 0

    def lost_now(self) -> bool:
        """True when this message is lost (dropped, or late inside a delay spike)."""
        lost = self._decide()
        if lost:
            self.lost += 1
        else:
            self.delivered += 1
        return lost

    def _decide(self) -> bool:
        if self._spike_left > 0:
            self._spike_left -= 1
            return True
        f = self.faults
        if self._spike_steps and self._rng.random() < f.spike_rate:
            self.spikes += 1
            self._spike_left = self._spike_steps - 1
            return True
        return f.drop_rate > 0 and self._rng.random() < f.drop_rate

    def counts(self) -> dict[str, int]:
        return {"delivered": self.delivered, "lost": self.lost, "spikes": self.spikes}


def make_injector(node, prefix: str, dt_s: float) -> LinkFaultInjector | None:
    """The injector configured by a node's `fault_*` parameters, or None when they are off."""
    faults = LinkFaults(drop_rate=float(node.get_parameter(f"{prefix}drop_rate").value),
                        spike_rate=float(node.get_parameter(f"{prefix}spike_rate").value),
                        spike_s=float(node.get_parameter(f"{prefix}spike_s").value))
    if not faults.active:
        return None
    return LinkFaultInjector(faults, dt_s, int(node.get_parameter(f"{prefix}seed").value))


def declare_fault_parameters(node, prefix: str, link: str) -> None:
    """`<prefix>drop_rate`, `spike_rate`, `spike_s`, `seed` for the link named `link`."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

    def ranged(description: str, high: float) -> ParameterDescriptor:
        return ParameterDescriptor(description=description, read_only=True,
                                   floating_point_range=[FloatingPointRange(
                                       from_value=0.0, to_value=high)])
    node.declare_parameter(f"{prefix}drop_rate", 0.0, ranged(
        f"fault injection: probability that a {link} message is lost", 0.99))
    node.declare_parameter(f"{prefix}spike_rate", 0.0, ranged(
        f"fault injection: probability per {link} message that a delay spike starts", 0.99))
    node.declare_parameter(f"{prefix}spike_s", 0.0, ranged(
        f"fault injection: duration of a {link} delay spike [s]", 60.0))
    node.declare_parameter(f"{prefix}seed", 7, ParameterDescriptor(
        description=f"fault injection: seed of the {link} faults", read_only=True,
        integer_range=[IntegerRange(from_value=0, to_value=2**31 - 1, step=1)]))
