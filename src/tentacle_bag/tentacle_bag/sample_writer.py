"""The in-process sample writer: a run without DDS writes the bag a graph run records."""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from tentacle_model import topics
from tentacle_model.bench import BenchPlant, BenchSample
from tentacle_ros import messages

from .cdr import CdrTemplate
from .store import rosbags_qos, typestore
from .writer import BagWriter

# The driver's sample topics of the bench, as a graph run's recorder stores them.
SAMPLE_TOPICS = [topics.BENCH_STRAIN, topics.BENCH_TEMPERATURE, topics.BENCH_POWER,
                 topics.BENCH_ENCODER,
                 topics.DUTY_CYCLE_APPLIED]


class SampleWriter:
    """
    The driver's topics of each firmware sample of an in-process run, written into a bag.

    The driver's topics of each firmware sample of an in-process run, written into a bag as a
    driver would publish them and the recorder store them (the same message trees, CDR by
    template).
    """

    def __init__(self, bag: Path, info: dict, start_ns: int | None = None,
                 extra_topics: dict | None = None,
                 sender: str = "identification_experiment", self_sensing: bool = False):
        """
        Start a bag of an in-process run.

        ``start_ns``: the ROS time of plant time 0 (default now: as a driver maps device time 0
        to the time it started, so the bag's timeline is the day it was recorded, not 1970).
        ``extra_topics``: more topics (name -> (type, Qos)) that ``write`` fills; ``sender``: the
        commands' DutyCycle.sender; ``self_sensing``: /bench/resistance too (``resistance``).
        """
        self.start_ns = time.time_ns() if start_ns is None else start_ns
        self.store = typestore()
        declared = {t: (topics.BENCH_TOPICS[t],
                        rosbags_qos(reliable=False, depth=5)) for t in SAMPLE_TOPICS}
        declared[topics.DUTY_CYCLE] = (topics.BENCH_TOPICS[topics.DUTY_CYCLE],
                                       rosbags_qos(reliable=True, depth=1))
        if self_sensing:
            declared[topics.BENCH_RESISTANCE] = (topics.BENCH_TOPICS[topics.BENCH_RESISTANCE],
                                                 rosbags_qos(reliable=False, depth=5))
        declared.update(extra_topics or {})
        self.types = {name: kind for name, (kind, _) in declared.items()}
        declared[topics.EXPERIMENT_INFO] = ("std_msgs/msg/String",
                                            rosbags_qos(reliable=True, depth=1,
                                                        transient_local=True))
        self.writer = BagWriter(bag, declared)
        self.sender = sender
        self.templates: dict[str,
                             # at the first sample: the variance is the plant's
                             CdrTemplate] | None = None
        self.info = dict(info)
        self.write_info(0.0)

    def write_info(self, t_s: float, **changes: Any) -> None:
        """Write the run's /experiment/info at plant time ``t_s``, with ``changes`` on top."""
        self.info.update(changes)
        self.writer.write(topics.EXPERIMENT_INFO, self.stamp(t_s)[0], self.store.serialize_cdr(
            self.store.types["std_msgs/msg/String"](data=json.dumps(self.info)),
            "std_msgs/msg/String"))

    def _templates(self, temperature_variance: float) -> dict[str, CdrTemplate]:
        """
        Build one CDR template per topic, from the trees the drivers publish.

        One CDR template per topic, from the trees the drivers publish
        (``tentacle_ros.messages``): the fields a sample changes are patched in, everything else is
        as live.
        """
        store = self.store

        def template(topic: str, tree: Callable[..., dict],
                     formats: dict[str, str]) -> CdrTemplate:
            """``tree(header, **fields)``: the topic's message; ``formats``: its varying fields."""
            msgtype = topics.BENCH_TOPICS[topic]

            def build(sec: int, nanosec: int, **fields: float) -> Any:
                return messages.to_rosbags(store, msgtype,
                                           tree(messages.header(sec, nanosec), **fields))
            return CdrTemplate(store, msgtype, build, {"sec": "<i", "nanosec": "<I", **formats})

        return {
            "/bench/strain": template("/bench/strain", messages.strain_message,
                                      {"strain": "<d", "displacement_m": "<d"}),
            "/bench/temperature": template(
                "/bench/temperature", lambda h,
                celsius: messages.temperature_message(h, celsius, temperature_variance),
                {"celsius": "<d"}),
            "/bench/power": template("/bench/power", messages.power_message,
                                     {"battery_v": "<f", "heater_a": "<f"}),
            "/bench/encoder": template("/bench/encoder", messages.encoder_message,
                                       {"spool_rad": "<d"}),
            **{kind: template("/duty_cycle", lambda h, duty,
                              sender=sender: messages.duty_message(h, [0], [duty], sender),
                              {"duty": "<f"})
               for kind, sender in (("applied", ""), ("command", self.sender))},
        }

    def stamp(self, t_s: float) -> tuple[int, int, int]:
        """Plant time -> (log time ns, sec, nanosec) on the bag's timeline."""
        ns = self.start_ns + int(round(t_s * 1e9))
        return ns, ns // 1_000_000_000, ns % 1_000_000_000

    def write(self, topic: str, t_s: float, build: Callable[[Any, Any], Any]) -> None:
        """Write one message on an extra topic at plant time ``t_s``; ``build(types, header)``."""
        ns, sec, nanosec = self.stamp(t_s)
        t = self.store.types
        stamp = t["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)
        header = t["std_msgs/msg/Header"](stamp=stamp, frame_id="bench")
        self.writer.write(topic, ns, self.store.serialize_cdr(build(t, header), self.types[topic]))

    def sample(self, plant: BenchPlant, command: float | None, s: BenchSample) -> None:
        """Write the driver's topics of the firmware sample ``s`` of ``plant``, and ``command``."""
        if self.templates is None:
            self.templates = self._templates(plant.params.sensors.thermocouple_noise_c ** 2)
        ns, sec, nanosec = self.stamp(s.time_s)
        g, w, tpl = plant.geometry, self.writer.write, self.templates
        w("/bench/strain", ns, tpl["/bench/strain"].serialize(
            sec=sec, nanosec=nanosec, strain=g.strain(s.encoder_counts),
            displacement_m=g.displacement_m(s.encoder_counts)))
        # NaN: the firmware flags its thermocouple; drivers publish none
        if math.isfinite(s.thermocouple_c):
            w("/bench/temperature", ns,
              tpl["/bench/temperature"].serialize(sec=sec, nanosec=nanosec,
                                                  celsius=s.thermocouple_c))
        w("/bench/power", ns,
          tpl["/bench/power"].serialize(sec=sec, nanosec=nanosec, battery_v=s.battery_v,
                                        heater_a=s.current_a))
        spool_rad = g.spool_angle_rad(s.encoder_counts)
        w("/bench/encoder", ns,
          tpl["/bench/encoder"].serialize(sec=sec, nanosec=nanosec, spool_rad=spool_rad))
        w("/duty_cycle/applied", ns,
          tpl["applied"].serialize(sec=sec, nanosec=nanosec, duty=s.duty))
        if command is not None:
            self.command(s.time_s, command)

    def resistance(self, t_s: float, channel: int, ohms: float, variance_ohm2: float,
                   pairs: int) -> None:
        """Write one RESISTANCE frame's /bench/resistance at device time ``t_s``."""
        self.write(topics.BENCH_RESISTANCE, t_s, lambda t, header: t[
            "tentacle_msgs/msg/WireResistance"](header=header, channel=channel, resistance=ohms,
                                                variance=variance_ohm2, samples=pairs))

    def command(self, t_s: float, duty: float) -> None:
        """Write the experiment's duty command at plant time ``t_s`` (/duty_cycle)."""
        if self.templates is None:
            raise RuntimeError("SampleWriter.command before the first sample")
        ns, sec, nanosec = self.stamp(t_s)
        self.writer.write("/duty_cycle", ns,
                          self.templates["command"].serialize(sec=sec, nanosec=nanosec, duty=duty))

    def close(self) -> None:
        self.writer.close()
