"""
preisach_server: tracks the hysteresis state from /bench/temperature and serves its inverse.

Every thermocouple sample (for a model identified on the estimated wire temperature, every
/bench/temperature_estimate of the bench controller's observer) updates the model
(``model_files.load_model`` file) and the predicted strain goes out on /bench/strain_model.
``InverseHysteresis`` answers from the current state without changing it; the call costs tens of
microseconds, so it never holds up the executor, and clients use ``call_async``. The load comes
from the
``load_n`` parameter, or from ``load_topic`` (std_msgs/Float64, N) when one is set.
It spins on rclpy's EventsExecutor (about half the CPU per message: faster than real time
it takes a thousand samples a second, and a late answer is a late feedforward), so its
diagnostics timer runs on the steady clock.
"""

from __future__ import annotations

import math

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from sensor_msgs.msg import Temperature
from std_msgs.msg import Float64
from tentacle_msgs.msg import Strain
from tentacle_msgs.srv import InverseHysteresis

from tentacle_model import topics
from tentacle_model.hysteresis import ModelError
from tentacle_model.model_files import load_model
from tentacle_ros import node_support as ns

STRAIN_MODEL = topics.BENCH_STRAIN_MODEL
INVERSE_SERVICE = topics.INVERSE_HYSTERESIS


class PreisachServer(Node):
    def __init__(self) -> None:
        super().__init__("preisach_server")
        model_file = ns.declare(self, "model_file", "",
                                "hysteresis model file (./tentacle identify)",
                                read_only=True)
        self.load_n = ns.declare(self, "load_n", math.nan,
                                 "actuator load, N (NaN: the model's first load); "
                                 "at run time the load comes from load_topic", read_only=True)
        load_topic = ns.declare(self, "load_topic", "",
                                "std_msgs/Float64 topic with the load, N ('' = none)",
                                read_only=True)
        if not model_file:
            raise ValueError("parameter 'model_file' is required")
        try:
            self.model = load_model(model_file)
        except ModelError as error:
            raise ValueError(str(error)) from None
        finite_loads = [x for x in self.model.loads_n if math.isfinite(x)]
        if not math.isfinite(self.load_n) and finite_loads:
            self.load_n = finite_loads[0]
        self._check_load(self.load_n)
        self.samples = 0
        self.queries = 0
        self.pub_strain = self.create_publisher(Strain, topics.local(STRAIN_MODEL), ns.SENSOR_QOS)
        self.pub_diagnostics = self.create_publisher(DiagnosticArray,
                                                     topics.local(topics.DIAGNOSTICS), 10)
        # A model is fed what it was identified on: the thermocouple, or the wire temperature the
        # bench controller's thermal observer estimates.
        self.input_topic = (topics.BENCH_TEMPERATURE_ESTIMATE if self.model.input_kind
                            == "estimated"
                            else topics.BENCH_TEMPERATURE)
        self.create_subscription(Temperature, topics.local(self.input_topic), self.on_temperature,
                                 ns.EVERY_SAMPLE_QOS)
        if load_topic:
            self.create_subscription(Float64, load_topic, self.on_load, ns.COMMAND_QOS)
        self.create_service(InverseHysteresis, topics.local(INVERSE_SERVICE), self.on_inverse)
        ns.steady_timer(self, 1.0, self.publish_diagnostics)
        self.get_logger().info(f"{self.model.kind} model from {model_file} "
                               f"({self.model.provenance.method}, loads {finite_loads or 'none'}, "
                               f"input {self.input_topic})")

    def _check_load(self, load_n: float) -> None:
        finite = [x for x in self.model.loads_n if math.isfinite(x)]
        if finite and math.isfinite(load_n) and not finite[0] - 0.25 <= load_n <= finite[-1] \
                + 0.25:
            self.get_logger().warning(f"load {load_n:g} N is outside the model's "
                                      f"{finite[0]:g}..{finite[-1]:g} N: "
                                      "the nearest surface is used", throttle_duration_sec=30.0)

    def on_load(self, msg: Float64) -> None:
        if math.isfinite(msg.data):
            self._check_load(msg.data)
            self.load_n = msg.data

    def on_temperature(self, msg: Temperature) -> None:
        if not math.isfinite(msg.temperature):
            return
        strain = self.model.update(msg.temperature,
                                   self.load_n if math.isfinite(self.load_n) else None)
        self.samples += 1
        out = Strain()
        out.header = msg.header
        out.strain = strain
        out.displacement_m = math.nan
        self.pub_strain.publish(out)

    def on_inverse(self, request, response):
        self.queries += 1
        load = request.load_n if math.isfinite(request.load_n) else self.load_n
        if not math.isfinite(request.strain_reference):
            response.success = False
            response.message = f"strain_reference {request.strain_reference} is not finite"
            return response
        detail = self.model.inverse_detail(request.strain_reference,
                                           load if math.isfinite(load) else None)
        response.success = True
        response.temperature_c = detail.temperature_c
        response.predicted_strain = detail.predicted_strain
        response.clamped = detail.clamped
        response.reachable_min = detail.reachable_min
        response.reachable_max = detail.reachable_max
        response.message = (f"target {request.strain_reference:.4f} outside the reachable "
                            f"{detail.reachable_min:.4f}..{detail.reachable_max:.4f}: clamped"
                            if detail.clamped else "ok")
        return response

    def publish_diagnostics(self) -> None:
        values = {"samples": self.samples, "queries": self.queries, "load_n": self.load_n,
                  "stored_extrema": len(self.model.extrema),
                  "last_temperature_c": self.model.last_temperature_c,
                  "strain": round(self.model.strain(), 5)}
        ns.publish_diagnostics(self, self.pub_diagnostics, "preisach_server", DiagnosticStatus.OK,
                               "ok", values)


def main(args: list[str] | None = None) -> int:
    return ns.spin_node(PreisachServer, "preisach_server", args, events_executor=True)


if __name__ == "__main__":
    raise SystemExit(main())
