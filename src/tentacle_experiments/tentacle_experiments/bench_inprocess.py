"""
A bench experiment in one process, without DDS.

A bench experiment in one process, without DDS: the virtual firmware over the plant, the
driver's duty guard and the bench controller's ``BenchLoop``, stepped sample by sample.

The loop is built from the same parameter file section as the controller node
(``bench_settings``), the guard and the firmware's limits from the mock driver's; the samples reach
the loop in the order the driver publishes them (strain first: the step uses the thermal observer
as it was after the previous sample), and a command computed on sample k is applied from sample
k+1, as the mock driver's lockstep applies it. The reference ticks at the reference generator's
rate; a load profile's ODrive torque at the load generator's, as the mock driver hands it to the
firmware. The bag holds the driver's topics, the reference, the commands and the controller's
status, so ``bench_metrics``, the plots and every bag reader take it as they take a graph run's.

With a self-sensing model the driver's self_sensing is on (its sensing pulses at the default
period) and the loop closes on ``SelfSensingEstimator``'s strain, as self_sensing_estimator
publishes it for each sample (its resistance frames first, then the sample's temperature), into
/bench/strain_self_sensed; the encoder's /bench/strain scores the run.

What it leaves out: DDS and process scheduling (the loop latency is not measured), and for ffb
the model service's round trip: the served model answers at once (it is updated on every
thermocouple sample, as preisach_server does, and asked at ``feedforward_rate_hz``).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import replace
from pathlib import Path

import yaml

from tentacle_bag import SampleWriter, rosbags_qos, timeline_check
from tentacle_bringup import (BENCH_CONTROLLERS, GraphError, bench_config,
                              bench_graph, by_role, share_config)
from tentacle_control.bench_loop import BenchLoop, FfbLaw, PidLaw
from tentacle_control.bench_settings import (FFB, GS, LOOP, PID_DEFAULTS,
                                             bench_loop, ffb_law, gs_law,
                                             model_load, resolve)
from tentacle_control.pid import Pid
from tentacle_control.pid_parameters import GAIN_NAMES, gains_from
from tentacle_control.references import parse_reference
from tentacle_driver.duty_guard import OVERHEAT_RELEASE_K, DutyGuard
from tentacle_driver.protocol import SENSE_PULSE_PERIOD_S, SenseSettings, wire_resistance
from tentacle_driver.virtual_firmware import (bench_firmware,
                                              driver_thermal_model, step_bench)
from tentacle_bringup import LOAD_GENERATOR_RATE_HZ
from tentacle_model.bench import BenchPlant, load_bench_params
from tentacle_model.hysteresis import PreisachModel
from tentacle_model.model_files import load_model
from tentacle_model.outputs import write_text
from tentacle_model.parameters import with_overrides
from tentacle_model.self_sensing import SelfSensingEstimator, SelfSensingModel
from tentacle_model.topics import BENCH_STRAIN_SELF_SENSED, BENCH_TOPICS

from .bench_results import (NEEDS_MODEL, BenchRun,
                            bench_metrics, bench_series, disturbance_metrics,
                            plot_bench, step_bounds, torque_spec)
from .graph_runs import END_MARGIN_S, finish_partial, start_partial
from .progress import progress

CONTROLLER_SENDER = "/{}"  # DutyCycle.sender: the node's fully qualified name in a graph


def ros_parameters(path: Path, node: str) -> dict:
    """Return the ``ros__parameters`` of ``node`` in a parameter file keyed ``/**/<node>``."""
    sections = yaml.safe_load(path.read_text()) or {}
    return dict((sections.get(f"/**/{node}") or {}).get("ros__parameters") or {})


class ServedModel:
    """
    What preisach_server does for ffb, answered at once.

    What preisach_server does for ffb, answered at once: the model follows every sample of its
    input (thermocouple or estimate); ``inverse`` is its temperature for a strain target.
    """

    def __init__(self, model: PreisachModel, load_n: float):
        self.model = model
        self.load_n = model_load(model, load_n)

    def observe(self, temperature_c: float) -> float:
        """Return the model's strain after a reading of its input (from the file's start state)."""
        return self.model.update(temperature_c, self.load_n)

    def inverse(self, strain: float) -> float:
        return self.model.inverse_detail(strain, self.load_n).temperature_c


def build_loop(run: BenchRun, controller: dict,
               loop_values: dict) -> tuple[BenchLoop, ServedModel | None, float]:
    """
    Build the controller's loop from its parameter file section.

    The controller's loop from its parameter file section (with the graph's overrides) and
    that section's resolved ``LOOP`` values; for ffb also the served model and its query period
    (s).
    """
    where = f"{run.controller}'s parameters"
    gains = gains_from({name: controller.get(name,
                                             getattr(PID_DEFAULTS, name)) for name in GAIN_NAMES})
    pid = Pid(**{name: getattr(gains, name) for name in GAIN_NAMES})
    loop = bench_loop(PidLaw(pid), loop_values)
    if run.controller == "gs":
        loop.law = gs_law(pid, resolve(GS, controller, where),
                          load_model(controller["model_file"]))
    if run.controller == "ffb":
        values = resolve(FFB, controller, where)
        loop.law = ffb_law(pid, values)
        return loop, ServedModel(load_model(controller["model_file"]), values["load_n"]), \
            1.0 / values["feedforward_rate_hz"]
    return loop, None, math.inf


def run_bench_inprocess(run: BenchRun, out_dir: Path) -> dict:
    """
    Run ``run`` in one process into ``out_dir`` (must not exist); return the metrics.

    ``run`` in one process into ``out_dir`` (must not exist): its bag, metrics.json and plot, as
    ``bench_graph_run.run_bench`` leaves them; returns the metrics.
    """
    if run.controller not in BENCH_CONTROLLERS:
        raise GraphError(f"unknown controller '{run.controller}' (have "
                         f"{', '.join(BENCH_CONTROLLERS)})")
    if run.controller in NEEDS_MODEL and run.model_file is None:
        raise GraphError(f"controller '{run.controller}' needs a model file (--model MODEL)")
    executable = by_role(bench_graph(run.controller))["controller"].name
    params_file = share_config(bench_config(run.controller))
    controller = ros_parameters(params_file, executable)
    if run.ambient_c is not None:
        controller["ambient_c"] = float(run.ambient_c)
    if run.controller in NEEDS_MODEL:
        controller.update(model_file=str(run.model_file), load_n=float(run.load_n))
    loop_values = resolve(LOOP, controller, f"{run.controller}'s parameters")
    loop, served, query_period_s = build_loop(run, controller, loop_values)
    driver = ros_parameters(params_file, "mock_driver")
    channel = loop_values["channel"]
    guard = DutyGuard({channel: float(driver.get("duty_max", [1.0])[0])}, timeout_s=math.inf,
                      overheat_c=run.overheat_c,
                      overheat_release_c=run.overheat_c - OVERHEAT_RELEASE_K)
    generator = ros_parameters(params_file, "reference_generator")
    reference_period_s = 1.0 / float(generator.get("rate_hz", 40.0))
    params = load_bench_params(run.plant_params, load_n=run.load_n, ambient_c=run.ambient_c)
    load_reference = run.load_reference()
    torque_reference = None
    if load_reference is not None:  # the ODrive's torque, as the graph's load generator plays it
        params = with_overrides(params, **{"load.mode": "motor"})
        torque_reference = parse_reference(torque_spec(load_reference, run),
                                           lead_s=load_reference.lead_s,
                                           hold_s=load_reference.hold_s)
    plant = BenchPlant(params)
    thermal = driver_thermal_model(str(driver.get("thermal_model_file", "")), virtual_plant=True)
    estimator = None if run.self_sensing_model is None else SelfSensingEstimator(
        SelfSensingModel.load(run.self_sensing_model), run.load_n)
    sense = SenseSettings(True, float(driver.get("sense_pulse_period_s", SENSE_PULSE_PERIOD_S))) \
        if estimator is not None else SenseSettings()
    firmware = bench_firmware(plant, guard.duty_max[channel], run.overheat_c, thermal=thermal,
                              sense=sense)
    period_s = 1.0 / plant.params.sensors.sample_rate_hz
    sender = CONTROLLER_SENDER.format(executable)

    partial = start_partial(out_dir)
    bag_dir = partial / "bag"
    info = {"experiment": f"bench {run.controller} (in process)", "load_n": run.load_n,
            "ambient_c": plant.params.environment.ambient_c, "reference": run.reference.spec,
            "finished": False}
    extra = {"/bench/strain_reference": (BENCH_TOPICS["/bench/strain_reference"],
                                         rosbags_qos(reliable=True, depth=1,
                                                     transient_local=True)),
             "/bench/controller_status": (BENCH_TOPICS["/bench/controller_status"],
                                          rosbags_qos(reliable=False, depth=5))}
    if estimator is not None:
        extra[BENCH_STRAIN_SELF_SENSED] = (BENCH_TOPICS[BENCH_STRAIN_SELF_SENSED],
                                           rosbags_qos(reliable=False, depth=5))
    recorder = SampleWriter(bag_dir, info, extra_topics=extra, sender=sender,
                            self_sensing=estimator is not None)
    applied, now = [0.0], [0.0]

    def on_frame(name: str, fields: dict) -> None:
        """Take a RESISTANCE frame into the bag and the estimator, as the driver publishes it."""
        if name != "resistance" or estimator is None:
            return
        _, ohms, variance, pairs = wire_resistance(fields)
        # stamped on the driver's clock, as its sample is (the firmware sends both from one tick)
        recorder.resistance(now[0], 0, ohms, variance, pairs)
        estimator.observe_resistance(now[0], ohms, variance, applied[0])
    started = time.monotonic()
    duration_s = run.reference.duration_s
    samples = int(round((duration_s + END_MARGIN_S) / period_s))
    t_reference = last_reference_s = next_reference_s = next_torque_s = -math.inf
    last_query_s = -math.inf
    true_peak_c = plant.temperature_c
    try:
        for k in range(samples):
            t = (k
                 # the driver's clock: one period per sample, as the mock driver counts
                 + 1) * period_s
            now[0] = t
            sample = replace(step_bench(firmware, guard.applied(t - period_s)[channel],
                                        on_frame), time_s=t)
            true_peak_c = max(true_peak_c, plant.temperature_c)
            if math.isfinite(sample.thermocouple_c):
                guard.observe_temperature(sample.thermocouple_c)
            if k == 0:
                t_reference = t  # the reference's clock starts with the first sample
            command = None
            if t + 1e-9 >= next_reference_s:  # the generator's tick: one period after the last
                value = run.reference.value(t - t_reference)
                loop.set_reference(value, 0.0 if k == 0 else t - last_reference_s)
                last_reference_s, next_reference_s = t, t + reference_period_s
                recorder.write("/bench/strain_reference", t, lambda types, _h, v=value:
                               types["std_msgs/msg/Float64"](data=float(v)))
            if torque_reference is not None and t + 1e-9 >= next_torque_s:
                firmware.send_load_torque(torque_reference.value(t - t_reference))
                if estimator is not None:
                    estimator.set_load(load_reference.value(t - t_reference))
                next_torque_s = t + 1.0 / LOAD_GENERATOR_RATE_HZ
            strain = plant.geometry.strain(sample.encoder_counts)
            if estimator is not None:
                applied[0] = sample.duty
                estimator.observe_power(sample.battery_v * sample.current_a)
                if math.isfinite(sample.thermocouple_c):
                    estimator.observe_temperature(sample.thermocouple_c)
                sensed = estimator.strain()
                if sensed is not None:
                    recorder.write(BENCH_STRAIN_SELF_SENSED, t, lambda types, header, v=sensed:
                                   types["tentacle_msgs/msg/Strain"](
                                       header=header, strain=float(v), displacement_m=math.nan))
                step = None if sensed is None else loop.step(sensed, t)
            else:
                step = loop.step(strain, t)
            if step is not None:
                command = step.duty
                guard.command([channel], [command], t, owner=sender)
                extras = loop.status_extras()
                recorder.write("/bench/controller_status", t, lambda types, header, s=step,
                               e=extras, st=strain:
                               types["tentacle_msgs/msg/BenchStatus"](
                                   header=header, controller=loop.law.status_name,
                                   reference=float(loop.reference),
                                   strain=float(st), duty_requested=float(s.requested),
                                   duty=float(s.duty),
                                   capped=bool(s.duty < s.requested),
                                   temperature_estimate_c=float(loop.observer.estimate_c
                                                                if loop.protect else math.nan),
                                   feedforward_c=float(e[0]), setpoint_c=float(e[1]),
                                   gain_factor=float(e[2]),
                                   compute_time_s=float(s.compute_time_s)))
            recorder.sample(plant, command, sample)
            estimate = loop.observe_thermocouple(t, sample.thermocouple_c)
            loop.observe_power(t, sample.battery_v, sample.current_a)
            loop.observe_applied(t, sample.duty)
            # The server's model follows its input: the reading, or the estimate the node
            # publishes.
            fed = estimate if served is not None and served.model.input_kind == "estimated" \
                else sample.thermocouple_c
            if served is not None and fed is not None:
                modelled = served.observe(fed)
                law: FfbLaw = loop.law  # type: ignore[assignment]
                law.cascade.observe_model_strain(modelled, strain, period_s)
                target = law.cascade.model_target()
                if target is not None and t - last_query_s >= query_period_s - 1e-9:
                    last_query_s = t
                    law.cascade.offer_feedforward(served.inverse(target), loop.reference, strain)
            if k % 400 == 0:
                progress(run.name, k / samples)
        recorder.write_info(samples * period_s, finished=True)
    finally:
        recorder.close()
    progress(run.name, 1.0)
    series = bench_series(bag_dir)
    metrics = bench_metrics(bag_dir, duration_s, run.overheat_c, series=series,
                            lead_s=run.reference.lead_s,
                            true_peak_c=true_peak_c)
    metrics["bag_timeline"] = timeline_check(bag_dir, duration_s + END_MARGIN_S)
    metrics["cooling_bound_s"], metrics["heating_bound_s"] = step_bounds(series, run)
    # the load generator starts with the first sample, as the reference does
    if load_reference is not None:
        metrics["disturbance"] = disturbance_metrics(series, load_reference,
                                                     recorder.start_ns * 1e-9 + t_reference)
    metrics["in_process"] = {"wall_s": round(time.monotonic() - started, 2),
                             "model_service": "answered at once"
                             if served is not None else None}
    write_text(partial / "metrics.json", json.dumps(metrics, indent=2) + "\n")
    plot_bench(series, partial / f"{run.name}.png", f"{run.name}: {run.controller} (in process), "
               f"{run.reference.spec}, {run.load_n:g} N", duration_s)
    finish_partial(partial, out_dir)
    return metrics
