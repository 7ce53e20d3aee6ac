"""One bench experiment through the real node graph, and its report from the bag.

mock_driver (faster than real time) + a controller + reference_generator + recorder run
as processes over DDS; when the reference has played out in sim time the graph is
stopped, the bag is read back, and metrics.json and a time–strain plot (fig. 3.10
style) are written from it. Everything goes to ``<dir>.partial`` first and is renamed
to ``<dir>`` only when complete.
"""

from __future__ import annotations

import copy
import json
import math
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from tentacle_bag import first_duty, read_bag, set_aside, timeline_check
from tentacle_control.metrics import (SETTLING_BAND, cooling_limited_split, held_reference, recovery_metrics,
                                      reference_steps, tracking_metrics)
from tentacle_control.model_service import SERVICE_FOUND_MESSAGE
from tentacle_control.references import LISTENING_MESSAGE, STARTED_MESSAGE, Reference, parse_reference
from tentacle_driver.publishers import STREAMING_MESSAGE
from tentacle_driver.virtual_device import DeviceProcess
from tentacle_model import topics
from tentacle_model.bench import BenchPlant, load_bench_params
from tentacle_model.outputs import write_text

from .graphs import BENCH_CONTROLLERS, GraphNode, bench_config, bench_graph, by_role
from .link_report import driver_values, link_metrics, loop_latency, outage_metrics
from .processes import Graph, GraphError, NodeSpec, free_domain_id
from .progress import progress
from .sim_clock import SimClock
from .virtual_hosts import VirtualHosts

LOAD_GENERATOR = "load_generator"  # the second reference_generator: the ODrive's torque for a load profile
LOAD_GENERATOR_RATE_HZ = 10.0  # its rate: the ODrive's torque is a setpoint, not a loop
REQUIRED_TOPICS = ["/bench/strain", "/bench/temperature", "/bench/strain_reference", "/duty_cycle"]
STATUS_TOPIC = topics.BENCH_CONTROLLER_STATUS
OPTIONAL_TOPICS = ["/duty_cycle/applied", STATUS_TOPIC]


def share_config(name: str) -> Path:
    """A parameter file of tentacle_bringup (installed share, else the source tree)."""
    try:
        from ament_index_python.packages import get_package_share_directory
        path = Path(get_package_share_directory("tentacle_bringup")) / "config" / name
        if path.is_file():
            return path
    except Exception:
        pass
    return Path(__file__).resolve().parents[1] / "config" / name


def start_partial(out_dir: Path) -> Path:
    """A fresh ``<out_dir>.partial`` to write a run into (a stale one, of an interrupted run, is set
    aside: its bag can still be recovered)."""
    partial = out_dir.with_name(out_dir.name + ".partial")
    if partial.exists():
        set_aside(partial)
    partial.mkdir(parents=True)
    return partial


def finish_partial(partial: Path, out_dir: Path) -> None:
    """The complete run takes the final name (an older run of that name is set aside)."""
    if out_dir.exists():
        set_aside(out_dir)
    partial.rename(out_dir)


@dataclass(frozen=True)
class BenchRun:
    name: str
    reference: Reference
    controller: str = "pid"
    load_n: float = 2.5
    ambient_c: float | None = None
    rate_factor: float = 20.0
    plant_params: Path | None = None
    overheat_c: float = 80.0
    model_file: Path | None = None
    lockstep_wait_s: float = 0.05  # 0: free-running (see mock_driver's lockstep_wait_s)
    # Disturbance: the load in N over the run (``levels:2.5:3.0:2.5``, same lead as the
    # reference, the rest split evenly), applied through the ODrive torque path.
    load_profile: str | None = None
    # mock: mock_driver (the plant inside the driver); serial: serial_driver over a virtual_device
    # (the firmware core on a pty with the same plant behind it), in real time only.
    driver: str = "mock"

    def load_reference(self) -> Reference | None:
        if self.load_profile is None:
            return None
        levels = parse_reference(self.load_profile).levels
        lead = self.reference.lead_s
        hold = (self.reference.duration_s - lead) / max(len(levels) - 1, 1)
        return parse_reference(self.load_profile, lead_s=lead, hold_s=hold)


NEEDS_MODEL = {"gs", "ffb"}
NEEDS_SERVER = {"ffb"}
# The model service answers outside the lockstep, after a wall-time delay that faster than
# real time is that many times longer in bench time, so ffb's error grows with the rate factor:
# its runs go no faster than this.
SERVED_MODEL_MAX_RATE_FACTOR = 10.0
# Faster than real time the machine is the limit. The driver and the controller run in
# lockstep (each sample waits for its answer), so slowing them changes nothing but the
# speed; the reference generator and the recorder are outside that loop and get the CPU
# first, so that the reference the controller sees and the bag keep sim time.
# In real time there is nothing to yield to: the driver and the controller are the loop, and the
# driver, which owns the heater's timeout, must not come last.
LOOP_NICENESS = 5
DRIVER_NICENESS = 10


def loop_niceness(real_time: bool) -> tuple[int, int]:
    """(driver's, controllers') niceness for a run: yielding faster than real time, none in it."""
    return (0, 0) if real_time else (DRIVER_NICENESS, LOOP_NICENESS)


@dataclass(frozen=True)
class LinkOutage:
    """The link between the two hosts pulled for ``length_s``, ``at_s`` after the reference generator starts (wall
    time; its reference begins a second or two later)."""

    at_s: float
    length_s: float


# Topics the bench host records of its own: what the driver published and applied, and the
# commands as they reached it, so that a network failure is measured where the heater is.
BENCH_HOST_TOPICS = ["/bench/strain", "/duty_cycle", "/duty_cycle/applied", "/diagnostics"]
# Real time: the run ends this long after the reference generator says it has finished (the
# controller's first step, which the metrics count from, came a little after its first tick).
REAL_TIME_END_MARGIN_S = 1.0
# Faster than real time the graph stops this much sim time after the reference has played out:
# the last samples are recorded, and the bag spans the experiment to within a percent.
END_MARGIN_S = 0.1
REAL_TIME_START_BUDGET_S = 60.0  # for the processes to start and discover each other


def run_bench(run: BenchRun, out_dir: Path, *, domain_id: int | None = None,
              series_out: dict | None = None, hosts: VirtualHosts | None = None,
              outage: LinkOutage | None = None, driver_side_bag: bool | None = None) -> dict:
    """Run ``run`` into ``out_dir`` (must not exist); returns the metrics dict.

    ``series_out``: filled with the run's ``bench_series``, for a caller that plots it again.
    ``hosts``: the graph split as in a lab, the driver on ``hosts.bench`` (with a recorder of
    its own, ``bag_bench/``), everything else on ``hosts.workstation``; in real time only
    (``rate_factor`` 1: the runner, outside both hosts, cannot follow /clock). ``outage``: the
    link between them pulled once mid-run; its effect is in ``metrics["outage"]``.
    ``driver_side_bag``: record ``bag_bench/`` beside the driver and compare it with ``bag/``
    in ``metrics["hosts"]`` (default: with two hosts); on one host it gives the same figures
    for comparison. A ``rate_factor`` of 1 runs in real time without sim time, as on the hardware.
    """
    if run.controller not in BENCH_CONTROLLERS:
        raise GraphError(f"unknown controller '{run.controller}' (have {', '.join(BENCH_CONTROLLERS)})")
    if run.controller in NEEDS_SERVER and run.rate_factor > SERVED_MODEL_MAX_RATE_FACTOR:
        run = replace(run, rate_factor=SERVED_MODEL_MAX_RATE_FACTOR)
    if run.controller in NEEDS_MODEL and run.model_file is None:
        raise GraphError(f"controller '{run.controller}' needs a model file (--model MODEL)")
    real_time = run.rate_factor == 1.0
    if run.driver not in ("mock", "serial"):
        raise GraphError(f"{run.name}: driver '{run.driver}' is not mock or serial")
    if run.driver == "serial" and not real_time:
        raise GraphError(f"{run.name}: the serial driver's virtual device runs in real time (rate factor 1)")
    if hosts is not None and not real_time:
        raise GraphError(f"{run.name}: a two-host run goes in real time (rate factor 1, not {run.rate_factor:g}): "
                         "the runner cannot follow /clock from outside both hosts")
    if outage is not None and hosts is None:
        raise GraphError(f"{run.name}: a link outage needs two hosts")
    workstation = hosts.workstation if hosts is not None else None
    bench_host = hosts.bench if hosts is not None else None
    driver_side_bag = hosts is not None if driver_side_bag is None else driver_side_bag
    nodes = by_role(bench_graph(run.controller, driver=f"{run.driver}_driver"))
    params_file = share_config(bench_config(run.controller))
    partial = start_partial(out_dir)
    domain_id = free_domain_id() if domain_id is None else domain_id
    graph = Graph(partial / "logs", domain_id)
    bag_dir = partial / "bag"
    # Faster than real time a controller process that the OS parks for 25 ms of wall time
    # misses 0.5 s of sim time: the timeout scales with the rate so that scheduling
    # jitter does not zero the heater, while a dead controller is still caught.
    # The driver waits for the recorder(s) and the controller to match its strain publisher,
    # so that the bag and the loop have the run from its first sample.
    driver_params = {"rate_factor": run.rate_factor, "load_n": run.load_n, "start_delay_s": 1.0,
                     "wait_for_subscribers": 3 if driver_side_bag else 2,
                     "overheat_c": run.overheat_c,
                     "command_timeout_s": min(60.0, 0.5 * max(1.0, run.rate_factor / 5.0)),
                     # Each sample waits (up to 50 ms) for the controller's answer to it, so
                     # a starved process slows the run instead of changing its result.
                     "lockstep_wait_s": run.lockstep_wait_s}
    load_reference = run.load_reference()
    if run.ambient_c is not None:
        driver_params["ambient_c"] = run.ambient_c
    if load_reference is not None:
        driver_params["load_mode"] = "motor"
    if run.plant_params is not None:
        driver_params["params_file"] = str(run.plant_params)
    sim = {} if real_time else {"use_sim_time": True}
    clock = None if real_time else SimClock(domain_id)
    device = None
    if run.driver == "serial":
        device, driver = serial_driver_spec(run, partial, driver_params, nodes["driver"], params_file)
    else:
        driver = NodeSpec.of(nodes["driver"], params_file, driver_params, niceness=loop_niceness(real_time)[0])
    outage_wall_ns: list[int] = []
    try:
        graph.start(NodeSpec.of(nodes["recorder"], params_file, {**sim, "output": str(bag_dir)}), workstation)
        if driver_side_bag:
            graph.start(NodeSpec("tentacle_bag", "recorder", "bench_recorder", [],
                                 {"output": str(partial / "bag_bench"), "topics": BENCH_HOST_TOPICS}), bench_host)
        controller_params = dict(sim)
        if run.ambient_c is not None:
            controller_params["ambient_c"] = run.ambient_c  # the thermal observer's Te
        if run.controller in NEEDS_SERVER:
            # Outside the lockstep (queried asynchronously): full priority, and a timeout of
            # half a second of wall time. In sim time that is rate_factor / 2 s: a shorter one
            # (3 s at 30x, i.e. 0.1 s of wall time) let a busy machine's scheduling hiccup drop
            # the feedforward mid-run (seen in the demo's 3.0 N sine).
            graph.start(NodeSpec.of(nodes["model_server"], params_file,
                                    {**sim, "model_file": str(run.model_file), "load_n": run.load_n}), workstation)
            controller_params.update(load_n=run.load_n,
                                     service_timeout_s=min(60.0, max(0.5, 0.5 * run.rate_factor)))
        elif run.controller in NEEDS_MODEL:
            controller_params.update(model_file=str(run.model_file), load_n=run.load_n)
        graph.start(NodeSpec.of(nodes["controller"], params_file, controller_params,
                                niceness=loop_niceness(real_time)[1]), workstation)
        if run.controller in NEEDS_SERVER:  # the feedforward from the run's first sample, however slow the start
            wait_for_log(graph, nodes["controller"].name, SERVICE_FOUND_MESSAGE, REAL_TIME_START_BUDGET_S, run.name)
        if real_time:  # the reference's clock starts with its process: the samples flow first
            graph.start(driver, bench_host)
            wait_for_log(graph, driver.name, STREAMING_MESSAGE, REAL_TIME_START_BUDGET_S, run.name)
        # The reference's clock waits for the controller and the recorder to hear it; under sim
        # time the driver (whose /clock it is) starts only once they do, so the reference's time 0
        # is the run's first sample and the recorder has the reference from there.
        graph.start(NodeSpec.of(nodes["reference"], params_file,
                                {**sim, "reference": run.reference.spec, "lead_s": run.reference.lead_s,
                                 "hold_s": run.reference.hold_s, "wait_for_subscribers": 2}), workstation)
        if not real_time:
            wait_for_log(graph, nodes["reference"].name, LISTENING_MESSAGE, REAL_TIME_START_BUDGET_S, run.name)
        if load_reference is not None:
            graph.start(NodeSpec("tentacle_control", "reference_generator", LOAD_GENERATOR, [],
                                 {**sim, "reference": torque_spec(load_reference, run), "topic": "/bench/load_torque",
                                  "lead_s": load_reference.lead_s, "hold_s": load_reference.hold_s,
                                  "rate_hz": LOAD_GENERATOR_RATE_HZ}), workstation)
        if not real_time:
            driver.parameters["wait_for_clock_subscribers"] = graph.sim_time_nodes() + 1  # + this runner's clock
            graph.start(driver)
        duration = run.reference.duration_s
        if clock is not None:
            wait_for_sim_time(clock, graph, run)
        else:
            wait_in_real_time(graph, run, hosts, outage, outage_wall_ns)
        progress(run.name, 1.0)
    finally:
        if hosts is not None and len(outage_wall_ns) == 1:  # never leave the link down, whatever failed
            outage_wall_ns.append(time.time_ns())
            hosts.link_up()
        killed = graph.stop()
        if clock is not None:
            clock.close()
        if device is not None:
            device.stop()
    if killed:
        raise GraphError(f"{run.name}: node(s) {', '.join(killed)} did not stop on SIGINT")
    series = bench_series(bag_dir)
    if series_out is not None:
        series_out.update(series)
    start_s = reference_start_s(graph, nodes["reference"].name)
    metrics = bench_metrics(bag_dir, duration, run.overheat_c, series=series, lead_s=run.reference.lead_s,
                            start_s=start_s)
    if start_s is not None and len(series["reference_t"]):
        # The bag alone knows only when the recorder first heard the reference: recompute with
        # bench_metrics(..., start_s=metrics["reference_start_s"]).
        metrics["reference_start_s"] = start_s
        metrics["reference_heard_after_s"] = round(float(series["reference_t"][0]) - start_s, 3)
    # Faster than real time the graph stops END_MARGIN_S of sim time after the reference; in real
    # time start-up and discovery come first, so only the bag's start is checked.
    metrics["bag_timeline"] = timeline_check(bag_dir, None if real_time else duration + END_MARGIN_S)
    metrics["cooling_bound_s"], metrics["heating_bound_s"] = step_bounds(series, run)
    if load_reference is not None:
        metrics["disturbance"] = disturbance_metrics(series, load_reference, reference_start_s(graph, LOAD_GENERATOR))
    if driver_side_bag:
        outage_s = (outage_wall_ns[0] * 1e-9, outage_wall_ns[1] * 1e-9) if outage_wall_ns else None
        metrics["hosts"] = {"discovery": hosts.discovery if hosts is not None else "one host",
                            **link_metrics(partial / "bag_bench", bag_dir, outage_s)}
    if outage_wall_ns:
        metrics["outage"] = outage_metrics(partial / "bag_bench", bag_dir, *outage_wall_ns,
                                           driver_params["command_timeout_s"])
    write_text(partial / "metrics.json", json.dumps(metrics, indent=2) + "\n")
    plot_bench(series, partial / f"{run.name}.png", f"{run.name}: {run.controller}, {run.reference.spec}, "
               f"{run.load_n:g} N", duration)
    finish_partial(partial, out_dir)
    return metrics


def serial_driver_spec(run: BenchRun, partial: Path, driver_params: dict, node: GraphNode,
                       params_file: Path) -> tuple[DeviceProcess, NodeSpec]:
    """A virtual Teensy (the firmware core, the plant of ``run``) on a pty in ``partial``, and the
    graph's serial_driver ``node`` for it, with the mock's limits."""
    link = partial / "ttyTeensy"
    args = ["--load-n", f"{run.load_n:g}"]
    if run.ambient_c is not None:
        args += ["--ambient-c", f"{run.ambient_c:g}"]
    if run.plant_params is not None:
        args += ["--params", str(run.plant_params)]
    if run.load_profile is not None:
        args += ["--load-mode", "motor"]
    device = DeviceProcess("bench", link, *args)
    if device.wait_for("plugged", 20.0) is None:
        error = device.stop()
        raise GraphError(f"{run.name}: the virtual device did not come up: {error.strip()[-500:]}")
    params = {"port": str(link), "profile": "bench", "overheat_c": driver_params["overheat_c"],
              "command_timeout_s": driver_params["command_timeout_s"]}
    if run.plant_params is not None:
        params["bench_params_file"] = str(run.plant_params)
    return device, NodeSpec.of(node, params_file, params)


def reference_start_s(graph: Graph, node: str) -> float | None:
    """The reference's time 0 (s, on the bag's clock) from the generator's log, None without the line."""
    for line in graph.log_text(node).splitlines():
        _, found, rest = line.partition(STARTED_MESSAGE)
        if found and rest.split():
            return int(rest.split()[0]) * 1e-9
    return None


def wait_for_log(graph: Graph, node: str, text: str, budget_s: float, run_name: str) -> None:
    """Until ``node`` logs ``text`` (a node's own word that it got somewhere), or the budget ends."""
    end = time.monotonic() + budget_s
    while not graph.log_has(node, text):
        graph.check()
        if time.monotonic() > end:
            raise GraphError(f"{run_name}: {node} did not log '{text}' within {budget_s:.0f} s; see its log in "
                             f"{graph.log_dir}")
        time.sleep(0.05)


def wait_for_sim_time(clock: SimClock, graph: Graph, run: BenchRun) -> None:
    """Until the reference has played out in sim time (the driver's /clock), or the wall budget ends."""
    duration = run.reference.duration_s
    wall_budget = 30.0 + 5.0 * duration / run.rate_factor
    waited = 0.0
    while clock.elapsed_s < duration + END_MARGIN_S:
        started = time.monotonic()
        clock.spin(0.2, until_s=duration + END_MARGIN_S)
        waited += time.monotonic() - started
        graph.check()
        progress(run.name, clock.elapsed_s / duration)
        if waited > wall_budget:
            raise GraphError(f"{run.name}: sim time reached only {clock.elapsed_s:.1f} of {duration:.1f} s "
                             f"in {waited:.0f} s of wall time (is the mock driver running?)")


def wait_in_real_time(graph: Graph, run: BenchRun, hosts: VirtualHosts | None, outage: LinkOutage | None,
                      outage_wall_ns: list[int]) -> None:
    """Until the reference has played out in wall time; pulls the link for ``outage`` on the way
    (``outage_wall_ns`` gets the system-clock times between which it was surely down: after
    ``link_down`` returned, and before ``link_up`` began, whose four ``ip`` calls take tens of
    milliseconds on a busy machine while the traffic already flows)."""
    duration = run.reference.duration_s
    started = time.monotonic()
    finished_s: float | None = None
    while finished_s is None or time.monotonic() - finished_s < REAL_TIME_END_MARGIN_S:
        elapsed = time.monotonic() - started
        if finished_s is None and graph.log_has("reference_generator", "finished"):
            finished_s = time.monotonic()
        if elapsed > duration + REAL_TIME_START_BUDGET_S:
            raise GraphError(f"{run.name}: the reference generator has not finished {elapsed:.0f} s after its "
                             f"start ({duration:.0f} s of reference); see its log in {graph.log_dir}")
        if outage is not None and hosts is not None:
            if not outage_wall_ns and elapsed >= outage.at_s:
                hosts.link_down()
                outage_wall_ns.append(time.time_ns())
            elif len(outage_wall_ns) == 1 and elapsed >= outage.at_s + outage.length_s:
                outage_wall_ns.append(time.time_ns())  # before: traffic may flow once link_up has begun
                hosts.link_up()
        time.sleep(0.05)
        graph.check()
        progress(run.name, elapsed / duration)


def torque_spec(load: Reference, run: BenchRun) -> str:
    """The load profile in N as the ODrive torque profile in N m (F r on the spool)."""
    radius = load_bench_params(run.plant_params).load.motor_spool_radius_m
    return "levels:" + ":".join(f"{force * radius:.6g}" for force in load.levels)


def disturbance_metrics(s: dict[str, np.ndarray], load: Reference, start_s: float | None = None) -> list[dict]:
    """Peak error and recovery time after each load step, timed from the load generator's start
    ``start_s`` (else the first strain reference in the bag)."""
    t0 = s["reference_t"][0] if start_s is None else start_s
    held = held_reference(s["strain_t"], s["reference_t"], s["reference"])
    valid = np.isfinite(held)
    events = [t0 + t for t in load.step_times_s]
    results = recovery_metrics(s["strain_t"][valid], s["strain"][valid], held[valid], events)
    for result, (before, after) in zip(results, zip(load.levels[:-1], load.levels[1:])):
        result.update(time_s=round(result["time_s"] - t0, 3), load_from_n=before, load_to_n=after)
    return results


def bench_series(bag_dir: Path) -> dict[str, np.ndarray]:
    """The time series an experiment report needs, from its bag (times in s).

    The reference comes from /bench/controller_status when the bag has it: the reference
    each control step used, on the samples' device time. A bag without it (another
    controller, ``ros2 bag record``) falls back to /bench/strain_reference at its log
    times, which lag by whatever the recorder lagged.
    """
    series = read_bag(bag_dir, REQUIRED_TOPICS + OPTIONAL_TOPICS, required=REQUIRED_TOPICS)
    strain = series["/bench/strain"]
    temperature = series["/bench/temperature"]
    status = series.get(STATUS_TOPIC)
    applied = series.get("/duty_cycle/applied")
    out = {
        "strain_t": strain.time_s, "strain": strain.values("strain"),
        "temperature_t": temperature.time_s,
        "temperature": temperature.values("temperature"),
    }
    if status is not None and status.messages:
        out["reference_t"] = status.time_s
        out["reference"] = status.values("reference")
        out["estimate_t"] = status.time_s
        out["estimate"] = status.values("temperature_estimate_c")
        out["setpoint"] = status.values("setpoint_c")
        out["capped"] = status.values("capped")
        out["compute_time_s"] = status.values("compute_time_s")
    else:
        reference = series["/bench/strain_reference"]
        out["reference_t"] = reference.log_time_s
        out["reference"] = reference.values("data")
    if applied is not None:
        out["duty_t"] = applied.time_s
        out["duty"] = first_duty(applied, math.nan)
    return out


def wire_peaks(series: dict[str, np.ndarray], diagnostics: dict, true_peak_c: float | None) -> dict:
    """The run's hottest wire, each figure labelled by what measured it: ``peak_temperature_c`` is
    the thermocouple's filtered reading, which trails a fast rise by seconds; these add the
    controller's observer estimate (``peak_wire_estimated_c``, from /bench/controller_status: the
    hardware's best figure) and the virtual plant's true wire
    (``peak_wire_true_c``: ``true_peak_c`` from an in-process run, else the mock driver's running
    peak in its diagnostics; None on hardware)."""
    estimate = series.get("estimate")
    if true_peak_c is None:
        value = driver_values(diagnostics).get("plant_peak_temperature_c")
        true_peak_c = float(value) if value is not None else None
    return {"peak_wire_estimated_c": round(float(np.nanmax(estimate)), 2) if estimate is not None and estimate.size
            else None,
            "peak_wire_true_c": None if true_peak_c is None else round(true_peak_c, 2),
            "peak_sources": {"peak_temperature_c": "thermocouple reading (filtered, lagged)",
                             "peak_wire_estimated_c": "the controller's thermal observer",
                             "peak_wire_true_c": "virtual plant's wire (simulation only)"}}


def bench_metrics(bag_dir: Path, duration_s: float, overheat_c: float = 80.0, *,
                  series: dict[str, np.ndarray] | None = None, lead_s: float = 0.0,
                  start_s: float | None = None, true_peak_c: float | None = None) -> dict:
    """Foundation metrics of a bench run, computed from its bag over the reference's span,
    plus rmse / max_abs_error from ``lead_s`` after the reference's start on; the peaks
    ``wire_peaks`` labels (``true_peak_c``: an in-process run's plant).

    ``series``: the bag's ``bench_series`` when the caller has already read it; ``start_s``: the
    reference's time 0 where the runner knows it (the generator's log), else the first
    reference in the bag, which discovery can make later than the start.
    """
    s = bench_series(bag_dir) if series is None else series
    reference_t, reference = s["reference_t"], s["reference"]
    t0 = reference_t[0] if start_s is None else start_s
    if t0 < reference_t[0] < t0 + lead_s:  # heard late but inside the lead, whose value held from the start
        reference_t, reference = np.concatenate(([t0], reference_t)), np.concatenate((reference[:1], reference))
    window = (s["strain_t"] >= t0) & (s["strain_t"] <= t0 + duration_s)
    t_window = (s["temperature_t"] >= t0) & (s["temperature_t"] <= t0 + duration_s)
    metrics = tracking_metrics(s["strain_t"][window], s["strain"][window], reference_t, reference,
                               temperature_t=s["temperature_t"][t_window],
                               temperature_c=s["temperature"][t_window], overheat_c=overheat_c,
                               lead_end=t0 + lead_s)
    result = metrics.to_json()
    result["strain_samples"] = int(window.sum())
    if "duty_t" in s:
        result["rmse_split_after_lead"] = cooling_limited_split(
            s["strain_t"][window], s["strain"][window], reference_t, reference, s["duty_t"], s["duty"],
            t_from=t0 + lead_s)
    diagnostics = read_bag(bag_dir, ["/diagnostics"])
    result["loop_latency"] = loop_latency(diagnostics)
    result.update(wire_peaks(s, diagnostics, true_peak_c))
    if "compute_time_s" in s:
        result["compute_time_us_median"] = float(np.median(s["compute_time_s"]) * 1e6)
        result["cap_events"] = int(np.count_nonzero(s["capped"][1:] & ~s["capped"][:-1]) + int(s["capped"][0]))
    return result


def step_bounds(s: dict[str, np.ndarray], run: BenchRun) -> tuple[list[float | None], list[float | None]]:
    """Physical limits of each step: (cooling, heating) bound lists, None where not applicable.

    One plant (same parameters) replays the applied duty of the bag; at each step a copy
    runs with the heater off (a downward step) or at full duty (an upward step) until the
    strain enters the target's 2 % band: no controller can settle faster than that.
    """
    params = load_bench_params(run.plant_params, load_n=run.load_n, ambient_c=run.ambient_c)
    period = 1.0 / params.sensors.sample_rate_hz
    duty_t, duty = s["duty_t"], s["duty"]
    plant = BenchPlant(params)
    replayed = 0
    cooling: list[float | None] = []
    heating: list[float | None] = []
    for t_step, before, after in reference_steps(s["reference_t"], s["reference"]):
        for value in duty[replayed:np.searchsorted(duty_t, t_step)]:
            plant.set_duty(float(value))
            plant.advance(period)
        replayed = max(replayed, int(np.searchsorted(duty_t, t_step)))
        branch = copy.deepcopy(plant)
        down = after < before
        branch.set_duty(0.0 if down else 1.0)
        limit = after * (1.0 + SETTLING_BAND) if down else after * (1.0 - SETTLING_BAND)

        def outside() -> bool:
            return branch.strain > limit if down else branch.strain < limit
        elapsed = 0.0
        while outside() and elapsed < 600.0:
            branch.advance(period)
            elapsed += period
        bound = None if outside() else elapsed
        cooling.append(bound if down else None)
        heating.append(None if down else bound)
    return cooling, heating


def plot_bench(s: dict[str, np.ndarray], png: Path, title: str, duration_s: float | None = None) -> None:
    """Time–strain (measured vs reference), temperature and duty of ``bench_series``, like fig. 3.10;
    ``duration_s``: the reference's span, the time axis's end (the bag runs on while the graph stops)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t0 = s["reference_t"][0]
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True, height_ratios=[3, 1.4, 1])
    axes[0].plot(s["strain_t"] - t0, s["strain"], color="tab:blue", label="measured strain")
    axes[0].step(s["reference_t"] - t0, s["reference"], where="post", color="tab:orange", linestyle="--",
                 label="reference")
    axes[0].set_ylabel("strain (eq. 2.18)")
    axes[0].legend(loc="best")
    axes[0].set_title(title)
    axes[0].grid(alpha=0.3)
    axes[1].plot(s["temperature_t"] - t0, s["temperature"], color="tab:red", label="thermocouple")
    if "estimate" in s and np.isfinite(s["estimate"]).any():
        axes[1].plot(s["estimate_t"] - t0, s["estimate"], color="tab:purple", linewidth=0.9,
                     label="observer (wire)")
    if "setpoint" in s and np.isfinite(s["setpoint"]).any():
        axes[1].plot(s["estimate_t"] - t0, s["setpoint"], color="tab:green", linewidth=0.8, linestyle="--",
                     label="T_ff + T_fb")
    axes[1].set_ylabel("temperature (°C)")
    axes[1].legend(loc="best", fontsize=7)
    axes[1].grid(alpha=0.3)
    if "duty" in s:
        axes[2].plot(s["duty_t"] - t0, 100.0 * s["duty"], color="tab:gray")
    axes[2].set_ylabel("duty (%)")
    axes[2].set_xlabel("time (s)")
    axes[2].grid(alpha=0.3)
    axes[2].set_xlim(0.0, duration_s)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)
