"""How parallel gensets share a load: the speed bias a master sets on each engine (its
``speed_bias`` input), written for `spool.microgrid.couple`'s `speed_bias` hook.

* `DroopStart` -- droop sharing: each engine's governor droops its own reference
  (``droop`` x rated speed x its load estimate); the master only sets, once, the
  bias that puts every unit's reference at nominal speed at its starting load, as
  an operator trims a droop genset before the event. After a step the frequency
  settles droop x load-fraction change low, and the units share in inverse
  proportion to their droops.
* `IsochronousSharing` -- load-sharing lines: every communication step the
  master measures each unit's load fraction (mechanical power over its
  ``rated_power``) and sets its bias from a PI on (its load fraction - the
  fleet's mean). The biases sum to zero, so the isochronous governors bring the
  frequency back to nominal while the PI brings the units to equal load
  fractions: they share in proportion to their ratings.
"""

from __future__ import annotations

from typing import Mapping, Sequence

from .cosim import Instance


def max_torque(inst: Instance) -> float:
    """The engine's maximum torque at its speed now [N.m], in initialization mode: the output the
    state-based engines show it in, or SimplifiedDiesel's 1 per unit."""
    name = "max_torque_at_speed" if inst.fmu.has("max_torque_at_speed") else "max_torque"
    return float(inst.get([name])[name])


class DroopStart:
    """Constant biases that start each drooping unit at nominal speed (see the module doc).

    Built in initialization mode from each unit's trim torque: at a steady start its governor's
    load estimate is that torque over the maximum torque at the speed, so the bias that puts its
    reference at the shaft's speed there is droop x rated speed x that fraction.
    """

    def __init__(self, engines: Sequence[Instance], torques: Sequence[float]):
        self.start = []
        for inst, torque in zip(engines, torques):
            y = inst.get(["droop", "rated_speed"])
            self.start.append(float(y["droop"]) * float(y["rated_speed"]) * torque / max_torque(inst))

    def __call__(self, t, outputs) -> list[float]:
        return list(self.start)


#: The load-sharing PI: speed bias in per unit of rated speed per unit of load-fraction error (kp)
#: and per unit of its integral (ki, 1/s). Slow against the governors (a few seconds), as the
#: analogue load-sharing modules of gensets are.
SHARING_KP = 0.02
SHARING_KI = 0.05


class IsochronousSharing:
    """Each unit's bias from a PI on (its load fraction - the mean); see the module doc."""

    def __init__(self, engines: Sequence[Instance], torques: Sequence[float], kp: float = SHARING_KP,
                 ki: float = SHARING_KI):
        rating = [inst.get(["rated_power", "rated_speed"]) for inst in engines]
        self.start = [0.0] * len(engines)
        self.rated_power = [float(r["rated_power"]) for r in rating]
        self.rated_speed = [float(r["rated_speed"]) for r in rating]
        self.kp, self.ki = kp, ki
        self.integral = [0.0] * len(engines)
        self.last_t: float | None = None

    def load_fractions(self, outputs: Sequence[Mapping[str, object]]) -> list[float]:
        return [float(y["mechanical_power"]) / p for y, p in zip(outputs, self.rated_power)]

    def __call__(self, t, outputs) -> list[float]:
        loads = self.load_fractions(outputs)
        mean = sum(loads) / len(loads)
        errors = [x - mean for x in loads]
        if self.last_t is not None and t > self.last_t:
            h = t - self.last_t
            self.integral = [i + h * e for i, e in zip(self.integral, errors)]
        self.last_t = t
        return [-(self.kp * e + self.ki * i) * w for e, i, w in zip(errors, self.integral, self.rated_speed)]
