"""
One bench experiment through the real node graph.

mock_driver (faster than real time) + a controller + reference_generator + recorder run
as processes over DDS; when the reference has played out in sim time the graph is
stopped and the bag is read back into metrics.json and a plot (``bench_results``).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, replace
from pathlib import Path

from tentacle_bag import timeline_check
from tentacle_bringup import (BENCH_CONTROLLERS, LOAD_GENERATOR, LOAD_GENERATOR_RATE_HZ, Graph,
                              GraphError, GraphNode, NodeSpec, VirtualHosts, bench_config,
                              bench_graph, by_role, free_domain_id,
                              share_config)
from tentacle_control.model_service import SERVICE_FOUND_MESSAGE
from tentacle_control.references import LISTENING_MESSAGE
from tentacle_control.self_sensing_estimator import ESTIMATOR_READY_MESSAGE
from tentacle_driver.publishers import STREAMING_MESSAGE
from tentacle_driver.virtual_device import DeviceProcess
from tentacle_model.outputs import write_text

from .bench_results import (NEEDS_MODEL, NEEDS_SERVER, BenchRun, bench_metrics,
                            bench_series, disturbance_metrics, plot_bench,
                            step_bounds, torque_spec)
from .graph_runs import (END_MARGIN_S, REAL_TIME_END_MARGIN_S,
                         REAL_TIME_START_BUDGET_S, finish_partial,
                         loop_niceness, reference_start_s, start_partial,
                         start_virtual_device, wait_for_log)
from .link_report import link_metrics, outage_metrics
from .progress import progress
from .sim_clock import SimClock

# The model service answers outside the lockstep, after a wall-time delay that faster than
# real time is that many times longer in bench time, so ffb's error grows with the rate factor:
# its runs go no faster than this.
SERVED_MODEL_MAX_RATE_FACTOR = 10.0


@dataclass(frozen=True)
class LinkOutage:
    """
    The link between the two hosts pulled for ``length_s``.

    The link between the two hosts pulled for ``length_s``, ``at_s`` after the reference
    generator starts (wall time; its reference begins a second or two later).
    """

    at_s: float
    length_s: float


# Topics the bench host records of its own: what the driver published and applied, and the
# commands as they reached it, so that a network failure is measured where the heater is.
BENCH_HOST_TOPICS = ["/bench/strain", "/duty_cycle", "/duty_cycle/applied", "/diagnostics"]


def run_bench(run: BenchRun, out_dir: Path, *, domain_id: int | None = None,
              series_out: dict | None = None, hosts: VirtualHosts | None = None,
              outage: LinkOutage | None = None, driver_side_bag: bool | None = None) -> dict:
    """
    Run ``run`` into ``out_dir`` (must not exist); returns the metrics dict.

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
        raise GraphError(f"unknown controller '{run.controller}' (have "
                         f"{', '.join(BENCH_CONTROLLERS)})")
    if run.controller in NEEDS_SERVER and run.rate_factor > SERVED_MODEL_MAX_RATE_FACTOR:
        run = replace(run, rate_factor=SERVED_MODEL_MAX_RATE_FACTOR)
    if run.controller in NEEDS_MODEL and run.model_file is None:
        raise GraphError(f"controller '{run.controller}' needs a model file (--model MODEL)")
    real_time = run.rate_factor == 1.0
    if run.driver not in ("mock", "serial"):
        raise GraphError(f"{run.name}: driver '{run.driver}' is not mock or serial")
    if run.driver == "serial" and not real_time:
        raise GraphError(f"{run.name}: the serial driver runs in real time (rate factor 1, not "
                         f"{run.rate_factor:g}): a Teensy, or the virtual device standing in for "
                         "one, keeps the wall clock")
    if run.port is not None and run.driver != "serial":
        raise GraphError(f"{run.name}: a port ({run.port}) is for the serial driver")
    if hosts is not None and not real_time:
        raise GraphError(f"{run.name}: a two-host run goes in real time (rate factor 1, not "
                         f"{run.rate_factor:g}): "
                         "the runner cannot follow /clock from outside both hosts")
    if outage is not None and hosts is None:
        raise GraphError(f"{run.name}: a link outage needs two hosts")
    workstation = hosts.workstation if hosts is not None else None
    bench_host = hosts.bench if hosts is not None else None
    driver_side_bag = hosts is not None if driver_side_bag is None else driver_side_bag
    # A Teensy on run.port is a real spring: the controller takes no file made on the virtual one
    # unless it is named.
    nodes = by_role(bench_graph(run.controller, driver=f"{run.driver}_driver",
                                virtual_plant=run.port is None))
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
    if run.self_sensing_model is not None:
        if load_reference is not None:
            raise GraphError(f"{run.name}: self-sensing with a load profile runs in process "
                             "(--in-process) or from the launch file: this runner's load "
                             "generator plays the ODrive's torque, which the estimator does not "
                             "take")
        driver_params["self_sensing"] = True
        # the controller listens to the estimator, not to /bench/strain: the recorder(s) do
        driver_params["wait_for_subscribers"] -= 1
    if run.ambient_c is not None:
        driver_params["ambient_c"] = run.ambient_c
    if load_reference is not None:
        driver_params["load_mode"] = "motor"
    if run.plant_params is not None:
        driver_params["params_file"] = str(run.plant_params)
    sim = {} if real_time else {"use_sim_time": True}
    clock = None if real_time else SimClock(domain_id)
    device, driver = driver_spec(run, partial, driver_params, nodes["driver"], params_file)
    outage_wall_ns: list[int] = []
    try:
        graph.start(NodeSpec.of(nodes["recorder"], params_file, {**sim, "output": str(bag_dir)}),
                    workstation)
        if driver_side_bag:
            graph.start(NodeSpec("tentacle_bag", "recorder", "bench_recorder", [],
                                 {"output": str(partial / "bag_bench"),
                                  "topics": BENCH_HOST_TOPICS}), bench_host)
        controller_params = dict(sim)
        if run.thermal_model_file:
            controller_params["thermal_model_file"] = run.thermal_model_file
        if run.ambient_c is not None:
            controller_params["ambient_c"] = run.ambient_c  # the thermal observer's Te
        if run.self_sensing_model is not None:
            # Before the controller: it closes on this node's strain from the first sample.
            graph.start(NodeSpec("tentacle_control", "self_sensing_estimator",
                                 "self_sensing_estimator", [],
                                 {**sim, "model_file": str(run.self_sensing_model),
                                  "load_n": run.load_n}), workstation)
            wait_for_log(graph, "self_sensing_estimator", ESTIMATOR_READY_MESSAGE,
                         REAL_TIME_START_BUDGET_S, run.name)
            controller_params["feedback"] = "self_sensing"
        if run.controller in NEEDS_SERVER:
            # Outside the lockstep (queried asynchronously): full priority, and a timeout of
            # half a second of wall time. In sim time that is rate_factor / 2 s: a shorter one
            # (3 s at 30x, i.e. 0.1 s of wall time) let a busy machine's scheduling hiccup drop
            # the feedforward mid-run (seen in the demo's 3.0 N sine).
            graph.start(NodeSpec.of(nodes["model_server"], params_file,
                                    {**sim, "model_file": str(run.model_file),
                                     "load_n": run.load_n}), workstation)
            controller_params.update(load_n=run.load_n,
                                     service_timeout_s=min(60.0, max(0.5, 0.5 * run.rate_factor)))
        elif run.controller in NEEDS_MODEL:
            controller_params.update(model_file=str(run.model_file), load_n=run.load_n)
        graph.start(NodeSpec.of(nodes["controller"], params_file, controller_params,
                                niceness=loop_niceness(real_time)[1]), workstation)
        # the feedforward from the run's first sample, however slow the start
        if run.controller in NEEDS_SERVER:
            wait_for_log(graph, nodes["controller"].name, SERVICE_FOUND_MESSAGE,
                         REAL_TIME_START_BUDGET_S, run.name)
        if real_time:  # the reference's clock starts with its process: the samples flow first
            graph.start(driver, bench_host)
            wait_for_log(graph, driver.name, STREAMING_MESSAGE, REAL_TIME_START_BUDGET_S, run.name)
        # The reference's clock waits for the controller and the recorder to hear it; under sim
        # time the driver (whose /clock it is) starts only once they do, so the reference's time 0
        # is the run's first sample and the recorder has the reference from there.
        graph.start(NodeSpec.of(nodes["reference"], params_file,
                                {**sim, "reference": run.reference.spec,
                                 "lead_s": run.reference.lead_s,
                                 "hold_s": run.reference.hold_s, "wait_for_subscribers": 2}),
                    workstation)
        if not real_time:
            wait_for_log(graph, nodes["reference"].name, LISTENING_MESSAGE,
                         REAL_TIME_START_BUDGET_S, run.name)
        if load_reference is not None:
            graph.start(NodeSpec("tentacle_control", "reference_generator", LOAD_GENERATOR, [],
                                 {**sim, "reference": torque_spec(load_reference, run),
                                  "topic": "/bench/load_torque",
                                  "lead_s": load_reference.lead_s, "hold_s": load_reference.hold_s,
                                  "rate_hz": LOAD_GENERATOR_RATE_HZ}), workstation)
        if not real_time:
            # + this runner's clock
            driver.parameters["wait_for_clock_subscribers"] = graph.sim_time_nodes() + 1
            graph.start(driver)
        duration = run.reference.duration_s
        if clock is not None:
            wait_for_sim_time(clock, graph, run)
        else:
            wait_in_real_time(graph, run, hosts, outage, outage_wall_ns)
        progress(run.name, 1.0)
    finally:
        # never leave the link down, whatever failed
        if hosts is not None and len(outage_wall_ns) == 1:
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
    metrics = bench_metrics(bag_dir, duration, run.overheat_c, series=series,
                            lead_s=run.reference.lead_s,
                            start_s=start_s)
    if start_s is not None and len(series["reference_t"]):
        # The bag alone knows only when the recorder first heard the reference: recompute with
        # bench_metrics(..., start_s=metrics["reference_start_s"]).
        metrics["reference_start_s"] = start_s
        metrics["reference_heard_after_s"] = round(float(series["reference_t"][0]) - start_s, 3)
    # Faster than real time the graph stops END_MARGIN_S of sim time after the reference; in real
    # time start-up and discovery come first, so only the bag's start is checked.
    metrics["bag_timeline"] = timeline_check(bag_dir,
                                             None if real_time else duration + END_MARGIN_S)
    metrics["cooling_bound_s"], metrics["heating_bound_s"] = step_bounds(series, run)
    if load_reference is not None:
        metrics["disturbance"] = disturbance_metrics(series, load_reference,
                                                     reference_start_s(graph, LOAD_GENERATOR))
    if driver_side_bag:
        outage_s = (outage_wall_ns[0] * 1e-9, outage_wall_ns[1] * 1e-9) if outage_wall_ns else None
        metrics["hosts"] = {"discovery": hosts.discovery if hosts is not None else "one host",
                            **link_metrics(partial / "bag_bench", bag_dir, outage_s)}
    if outage_wall_ns:
        metrics["outage"] = outage_metrics(partial / "bag_bench", bag_dir, *outage_wall_ns,
                                           driver_params["command_timeout_s"])
    write_text(partial / "metrics.json", json.dumps(metrics, indent=2) + "\n")
    plot_bench(series, partial / f"{run.name}.png",
               f"{run.name}: {run.controller}, {run.reference.spec}, "
               f"{run.load_n:g} N", duration)
    finish_partial(partial, out_dir)
    return metrics


def driver_spec(run: BenchRun, partial: Path, driver_params: dict, node: GraphNode,
                params_file: Path) -> tuple[DeviceProcess | None, NodeSpec]:
    """Return the run's device (None but a virtual one) and its driver node, mock or serial."""
    if run.driver == "serial":
        return serial_driver_spec(run, partial, driver_params, node, params_file)
    return None, NodeSpec.of(node, params_file, driver_params,
                             niceness=loop_niceness(run.rate_factor == 1.0)[0])


def serial_driver_spec(run: BenchRun, partial: Path, driver_params: dict, node: GraphNode,
                       params_file: Path) -> tuple[DeviceProcess | None, NodeSpec]:
    """
    Return the device and the graph's serial_driver node for it, with the mock's limits.

    On ``run.port`` (a Teensy) there is no device to start; without one, a virtual Teensy (the
    firmware core, the plant of ``run``) on a pty in ``partial`` stands in for it. ``run``: a
    BenchRun, or any run with its ``name``, ``port``, ``load_n``, ``ambient_c``,
    ``plant_params`` and ``load_profile`` (an identification program's ``ProgramRun``).
    """
    partial.mkdir(parents=True, exist_ok=True)
    params = {"profile": "bench", "overheat_c": driver_params["overheat_c"],
              "command_timeout_s": driver_params["command_timeout_s"],
              "self_sensing": bool(driver_params.get("self_sensing", False))}
    thermal_model_file = getattr(run, "thermal_model_file", "")
    if thermal_model_file:  # the firmware's overheat cut predicts the wire with it
        params["thermal_model_file"] = thermal_model_file
    if run.plant_params is not None:
        params["bench_params_file"] = str(run.plant_params)
    if run.port is not None:
        return None, NodeSpec.of(node, params_file, {**params, "port": run.port})
    args = ["--load-n", f"{run.load_n:g}"]
    if run.ambient_c is not None:
        args += ["--ambient-c", f"{run.ambient_c:g}"]
    if run.plant_params is not None:
        args += ["--params", str(run.plant_params)]
    if run.load_profile is not None:
        args += ["--load-mode", "motor"]
    device, link = start_virtual_device("bench", partial, run.name, *args)
    return device, NodeSpec.of(node, params_file, {**params, "port": str(link)})


def wait_for_sim_time(clock: SimClock, graph: Graph, run: BenchRun) -> None:
    """Wait until the reference has played out in sim time, or the wall budget ends."""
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
            raise GraphError(f"{run.name}: sim time reached only {clock.elapsed_s:.1f} of "
                             f"{duration:.1f} s "
                             f"in {waited:.0f} s of wall time (is the mock driver running?)")


def wait_in_real_time(graph: Graph, run: BenchRun, hosts: VirtualHosts | None,
                      outage: LinkOutage | None,
                      outage_wall_ns: list[int]) -> None:
    """
    Wait until the reference has played out in wall time, pulling the link on the way.

    Until the reference has played out in wall time; pulls the link for ``outage`` on the way
    (``outage_wall_ns`` gets the system-clock times between which it was surely down: after
    ``link_down`` returned, and before ``link_up`` began, whose four ``ip`` calls take tens of
    milliseconds on a busy machine while the traffic already flows).
    """
    duration = run.reference.duration_s
    started = time.monotonic()
    finished_s: float | None = None
    while finished_s is None or time.monotonic() - finished_s < REAL_TIME_END_MARGIN_S:
        elapsed = time.monotonic() - started
        if finished_s is None and graph.log_has("reference_generator", "finished"):
            finished_s = time.monotonic()
        if elapsed > duration + REAL_TIME_START_BUDGET_S:
            raise GraphError(f"{run.name}: the reference generator has not finished {elapsed:.0f} "
                             "s after its "
                             f"start ({duration:.0f} s of reference); see its log in "
                             f"{graph.log_dir}")
        if outage is not None and hosts is not None:
            if not outage_wall_ns and elapsed >= outage.at_s:
                hosts.link_down()
                outage_wall_ns.append(time.time_ns())
            elif len(outage_wall_ns) == 1 and elapsed >= outage.at_s + outage.length_s:
                # before: traffic may flow once link_up has begun
                outage_wall_ns.append(time.time_ns())
                hosts.link_up()
        time.sleep(0.05)
        graph.check()
        progress(run.name, elapsed / duration)
