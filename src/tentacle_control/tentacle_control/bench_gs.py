"""bench_gs: bench_pid with the loop gain scheduled on the model's dε/dT (thesis §3.6).

Same parameters as bench_pid, plus the model file and the schedule; the node keeps its
own copy of the hysteresis state from the thermocouple (what preisach_server does), so
each control step needs no service round trip.
"""

from __future__ import annotations

import math

from tentacle_model import node_support as ns
from tentacle_model.hysteresis import ModelError, load_model

from .bench_pid import BenchPid
from .gain_schedule import GainScheduledPid, Schedule


class BenchGs(BenchPid):
    def __init__(self) -> None:
        super().__init__("bench_gs")
        model_file = ns.declare(self, "model_file", "", "hysteresis model file", read_only=True)
        load_n = ns.declare(self, "load_n", math.nan, "load, N (NaN: the model's first)", read_only=True)
        schedule = Schedule(
            ns.declare(self, "slope_reference", 0.04, "d(strain)/dT at which p, i, d apply, 1/K",
                       read_only=True, low=1e-6),
            ns.declare(self, "gain_min", 0.3, "lowest schedule factor", read_only=True, low=0.01),
            ns.declare(self, "gain_max", 4.0, "highest schedule factor", read_only=True, low=0.01))
        if not model_file:
            raise ValueError("parameter 'model_file' is required")
        try:
            model = load_model(model_file)
            schedule.validate()
        except ModelError as error:
            raise ValueError(str(error)) from None
        load = load_n if math.isfinite(load_n) else next((x for x in model.loads_n if math.isfinite(x)), None)
        standby_margin_c = ns.declare(self, "standby_margin_c", 2.0,
                                      "pre-heat to this far below the model's heating onset while the wire is "
                                      "fully martensite, K (0 = off)", read_only=True, low=0.0, high=30.0)
        standby_gain = ns.declare(self, "standby_gain", 0.1, "pre-heating duty per K below the standby "
                                  "temperature (thermal observer's estimate)", read_only=True, low=0.0, high=10.0)
        self.controller = GainScheduledPid(self.pid, model, schedule, load, standby_margin_c, standby_gain)

    STATUS_NAME = "gs"

    def observe_temperature(self, temperature_c: float) -> None:
        self.controller.observe_temperature(temperature_c)

    def status_extras(self) -> tuple[float, float, float]:
        return math.nan, math.nan, self.controller.factor

    def duty_floor(self) -> float:
        return self.controller.standby_duty(self.observer.estimate_c)


def main(args: list[str] | None = None) -> int:
    return ns.spin_node(BenchGs, "bench_gs", args, events_executor=True)


if __name__ == "__main__":
    raise SystemExit(main())
