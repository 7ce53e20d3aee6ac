"""bench_gs: the bench controller with the loop gain scheduled on the model's dε/dT (thesis §3.6).

Same parameters as bench_pid, plus the model file and the schedule; the law
(``bench_loop.GsLaw``) keeps its own copy of the hysteresis state from the thermocouple (what
preisach_server does), so each control step needs no service round trip.
"""

from __future__ import annotations

from tentacle_model.hysteresis import ModelError, load_model
from tentacle_ros import node_support as ns

from .bench_pid import BenchPid, declare_settings
from .bench_settings import GS, gs_law


class BenchGs(BenchPid):
    def __init__(self) -> None:
        super().__init__("bench_gs")
        settings = declare_settings(self, GS)
        if not settings["model_file"]:
            raise ValueError("parameter 'model_file' is required")
        try:
            self.loop.law = gs_law(self.pid, settings, load_model(settings["model_file"]))
        except ModelError as error:
            raise ValueError(str(error)) from None


def main(args: list[str] | None = None) -> int:
    return ns.spin_node(BenchGs, "bench_gs", args, events_executor=True)


if __name__ == "__main__":
    raise SystemExit(main())
