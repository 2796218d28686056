"""Groups for the federation tests, importable by the federate processes `run_helics` starts
(they inherit this process's import path): pure-Python first-order lags, and single FMUs.

No pytest here: the federate processes import this module.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from spool.cosim import Connection, Fmu, ParticipantError, Prefixed, find_fmu


class Lag:
    """y' = (gain * u + bias + offset * k - y) / tau, exact over a step; `k` an Integer-like
    input (set rounds it, as an FMU's Integer does), `steps` an integer output, `rising` a flag.

    `fail_at`: do_step raises from that time on (the failing federate of the tests).
    """

    def __init__(self, name: str, tau: float, gain: float = 1.0, bias: float = 0.0, y0: float = 0.0,
                 offset: float = 0.0, fail_at: float | None = None):
        self.name = name
        self.tau, self.gain, self.bias, self.offset, self.fail_at = tau, gain, bias, offset, fail_at
        self.y, self.u, self.k, self.steps, self.rising = y0, 0.0, 0, 0, False
        self.warnings: list = []
        self.log: list = []
        self.output_names = [f"{name}.y", f"{name}.steps", f"{name}.rising"]
        self.units = {f"{name}.y": "m", f"{name}.u": "m", f"{name}.k": None, f"{name}.steps": None,
                      f"{name}.rising": None}
        self.display_units: dict = {}

    def target(self) -> float:
        return self.gain * self.u + self.bias + self.offset * self.k

    def outputs(self) -> dict:
        return {f"{self.name}.y": self.y, f"{self.name}.steps": self.steps, f"{self.name}.rising": self.rising}

    def set(self, values) -> None:
        for key, value in values.items():
            if key == f"{self.name}.k":
                self.k = int(value)
            elif key == f"{self.name}.u":
                self.u = float(value)
            else:
                raise KeyError(f"{self.name} has no input {key!r}")

    def do_step(self, t: float, h: float) -> None:
        if self.fail_at is not None and t >= self.fail_at - 1e-12:
            raise ParticipantError(f"{self.name} gave up at t = {t:g} s")
        target = self.target()
        y = target + (self.y - target) * math.exp(-h / self.tau)
        self.rising = y > self.y
        self.y = y
        self.steps += 1


@dataclass
class ToyGroup:
    """Lags stepped together; a late start sets each lag to its steady state at the inputs given."""

    participants: list
    connections: list = field(default_factory=list)

    def start(self, inputs) -> None:
        for p in self.participants:
            mine = {k: v for k, v in inputs.items() if k in p.units}
            if mine:
                p.set(mine)
                p.y = p.target()

    def free(self) -> None:
        pass


def lag(name: str, **kwargs) -> ToyGroup:
    return ToyGroup([Lag(name, **kwargs)])


def lag_pair(first: dict, second: dict) -> ToyGroup:
    """Two lags in one group, the first's y feeding the second's u inside it."""
    a, b = Lag(**first), Lag(**second)
    return ToyGroup([a, b], [Connection(a, f"{a.name}.y", b, f"{b.name}.u")])


@dataclass
class FmuGroup:
    """One FMU instance, named ``prefix + variable``: entered with its parameters and inputs
    (and the start values given), then out of initialization mode."""

    fmu: str
    prefix: str
    parameters: dict
    inputs: dict

    def __post_init__(self):
        self.instance = Fmu.open(find_fmu(self.fmu)).instance(self.prefix.rstrip("."))
        self.participants = [Prefixed(self.instance, self.prefix)]
        self.connections: list = []

    def start(self, inputs) -> None:
        given = {k.removeprefix(self.prefix): v for k, v in inputs.items()}
        self.instance.enter(self.parameters, {**self.inputs, **given})
        self.instance.exit_initialization_mode()

    def free(self) -> None:
        self.instance.free()


def fmu(name: str, prefix: str, parameters: dict | None = None, inputs: dict | None = None) -> FmuGroup:
    return FmuGroup(name, prefix, parameters or {}, inputs or {})
