"""
One tentacle experiment through the real node graph.

One tentacle experiment through the real node graph: mock_driver (tentacle profile), the six
axis controllers (one process of six nodes, or six processes), reference_generator and recorder
over DDS; the bag then goes to ``tentacle_results``.

Faster than real time the loop runs in lockstep, as the bench's does: each sample waits (up to
``LOCKSTEP_WAIT_S`` of wall time) until all six controllers have answered it, so the rate factor
changes the wall time and not the figures. In real time nothing waits, as on the hardware.
"""

from __future__ import annotations

import time
from pathlib import Path

import yaml

from tentacle_bringup import (TENTACLE_CONFIG, Graph, GraphError, NodeSpec,
                              by_role, free_domain_id, share_config,
                              tentacle_graph)
from tentacle_control.tentacle_references import AXES
from tentacle_driver.publishers import STREAMING_MESSAGE
from tentacle_model.tentacle import load_tentacle_params

from .graph_runs import (END_MARGIN_S, REAL_TIME_END_MARGIN_S,
                         REAL_TIME_START_BUDGET_S, loop_niceness,
                         start_partial, wait_for_log)
from .progress import progress
from .sim_clock import SimClock
from .tentacle_results import TentacleRun, finish_tentacle_run

# a stalled controller costs a run this much wall time, once: six answers a sample
LOCKSTEP_WAIT_S = 0.5


def run_tentacle(run: TentacleRun, out_dir: Path, *, domain_id: int | None = None) -> dict:
    """Run ``run`` into ``out_dir``; returns the metrics dict."""
    config = share_config(TENTACLE_CONFIG)
    try:
        nodes = by_role(tentacle_graph(yaml.safe_load(config.read_text()), run.controller,
                                       layout=run.layout))
    except ValueError as error:
        raise GraphError(str(error)) from None
    partial = start_partial(out_dir)
    domain_id = free_domain_id() if domain_id is None else domain_id
    graph = Graph(partial / "logs", domain_id)
    bag_dir = partial / "bag"
    fast = run.rate_factor != 1.0
    sim = {"use_sim_time": True} if fast else {}
    driver_niceness, controller_niceness = loop_niceness(real_time=not fast)
    driver = {"rate_factor": run.rate_factor, "start_delay_s": 1.0,
              "wait_for_subscribers": 1 + len(AXES),
              "command_timeout_s": 0.5 * max(1.0, run.rate_factor / 2.0),
              "diagnostics_period_s": 1.0}
    controllers = dict(sim)
    if fast:
        # /clock every sample: the reference generator, on sim time, then ticks where the samples
        # are.
        sample_period_s = 1.0 / load_tentacle_params(run.plant_params).sample_rate_hz
        driver.update(lockstep_wait_s=LOCKSTEP_WAIT_S, lockstep_answers=len(AXES),
                      clock_period_s=sample_period_s)
        controllers["lockstep"] = True
    if run.plant_params is not None:
        driver["params_file"] = str(run.plant_params)
    clock = SimClock(domain_id) if fast else None
    started = time.monotonic()
    try:
        graph.start(NodeSpec.of(nodes["recorder"], config, {**sim, "output": str(bag_dir)}))
        for role in ["axes"] if "axes" in nodes else AXES:
            graph.start(NodeSpec.of(nodes[role], config, controllers,
                                    niceness=controller_niceness))
        driver_spec = NodeSpec.of(nodes["driver"], config, driver, niceness=driver_niceness)
        # as on the bench: the reference's clock starts with its process, once the samples flow
        if not fast:
            graph.start(driver_spec)
            wait_for_log(graph, driver_spec.name, STREAMING_MESSAGE, REAL_TIME_START_BUDGET_S,
                         run.name)
        graph.start(NodeSpec.of(nodes["reference"], config,
                                {**sim, "reference": run.reference.spec,
                                 "lead_s": run.reference.lead_s,
                                 "hold_s": run.reference.hold_s}))
        # As on the bench: faster than real time the reference generator and the recorder get
        # the CPU first, so that the references keep sim time; in real time nothing yields.
        # Under sim time the driver, whose /clock it is, starts last: the reference's time 0 is
        # then its first sample.
        if fast:
            # + this runner
            driver_spec.parameters["wait_for_clock_subscribers"] = graph.sim_time_nodes() + 1
            graph.start(driver_spec)
        duration = run.reference.duration_s
        budget = 60.0 + 5.0 * duration / run.rate_factor
        finished_s: float | None = None
        while True:
            if clock is not None:
                elapsed = clock.elapsed_s
                if elapsed >= duration + END_MARGIN_S:
                    break
                clock.spin(0.2, until_s=duration + END_MARGIN_S)
            else:
                elapsed = time.monotonic() - started
                if finished_s is None and graph.log_has(nodes["reference"].name, "finished"):
                    finished_s = time.monotonic()
                if finished_s is not None and time.monotonic() - finished_s \
                        >= REAL_TIME_END_MARGIN_S:
                    break
                time.sleep(0.2)
            graph.check()
            progress(run.name, min(elapsed / duration, 1.0))
            if time.monotonic() - started > budget:
                raise GraphError(f"{run.name}: the reference ({duration:.1f} s) had not played "
                                 "out after "
                                 f"{budget:.0f} s of wall time; see the logs in {graph.log_dir}")
        progress(run.name, 1.0)
    finally:
        killed = graph.stop()
        if clock:
            clock.close()
    if killed:
        raise GraphError(f"{run.name}: node(s) {', '.join(killed)} did not stop on SIGINT")
    # In real time the samples flow before the reference starts: only the bag's start is checked.
    return finish_tentacle_run(run, partial, out_dir, duration + END_MARGIN_S if fast else None)
