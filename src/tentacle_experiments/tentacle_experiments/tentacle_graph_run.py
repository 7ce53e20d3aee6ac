"""One tentacle experiment through the real node graph: mock_driver (tentacle profile), six
axis_controller processes, reference_generator and recorder over DDS; the bag then goes to
``tentacle_results``.
"""

from __future__ import annotations

import time
from pathlib import Path

import yaml

from tentacle_bringup import (TENTACLE_CONFIG, Graph, GraphError, NodeSpec,
                              by_role, free_domain_id, share_config,
                              tentacle_graph)
from tentacle_control.tentacle_references import AXES

from .graph_runs import END_MARGIN_S, loop_niceness, start_partial
from .progress import progress
from .sim_clock import SimClock
from .tentacle_results import TentacleRun, finish_tentacle_run


def run_tentacle(run: TentacleRun, out_dir: Path, *, domain_id: int | None = None) -> dict:
    """Run ``run`` into ``out_dir``; returns the metrics dict."""
    config = share_config(TENTACLE_CONFIG)
    try:
        nodes = by_role(tentacle_graph(yaml.safe_load(config.read_text()), run.controller))
    except ValueError as error:
        raise GraphError(str(error)) from None
    partial = start_partial(out_dir)
    domain_id = free_domain_id() if domain_id is None else domain_id
    graph = Graph(partial / "logs", domain_id)
    bag_dir = partial / "bag"
    fast = run.rate_factor != 1.0
    sim = {"use_sim_time": True} if fast else {}
    driver_niceness, controller_niceness = loop_niceness(real_time=not fast)
    driver = {"rate_factor": run.rate_factor, "start_delay_s": 1.0, "wait_for_subscribers": 1 + len(AXES),
              "command_timeout_s": 0.5 * max(1.0, run.rate_factor / 2.0), "diagnostics_period_s": 1.0}
    if run.plant_params is not None:
        driver["params_file"] = str(run.plant_params)
    clock = SimClock(domain_id) if fast else None
    started = time.monotonic()
    try:
        graph.start(NodeSpec.of(nodes["recorder"], config, {**sim, "output": str(bag_dir)}))
        for axis in AXES:
            graph.start(NodeSpec.of(nodes[axis], config, sim, niceness=controller_niceness))
        graph.start(NodeSpec.of(nodes["reference"], config, {**sim, "reference": run.reference.spec,
                                                            "lead_s": run.reference.lead_s,
                                                            "hold_s": run.reference.hold_s}))
        # As on the bench: faster than real time the reference generator and the recorder get
        # the CPU first, so that the references keep sim time; in real time nothing yields.
        if fast:
            driver["wait_for_clock_subscribers"] = graph.sim_time_nodes() + 1  # + this runner's clock
        graph.start(NodeSpec.of(nodes["driver"], config, driver, niceness=driver_niceness))
        duration = run.reference.duration_s
        budget = 60.0 + 5.0 * duration / run.rate_factor
        while True:
            elapsed = clock.elapsed_s if clock else max(0.0, time.monotonic() - started - 3.0)
            if elapsed >= duration + END_MARGIN_S:
                break
            (clock.spin(0.2, until_s=duration + END_MARGIN_S) if clock else time.sleep(0.2))
            graph.check()
            progress(run.name, elapsed / duration)
            if time.monotonic() - started > budget:
                raise GraphError(f"{run.name}: sim time reached only {elapsed:.1f} of {duration:.1f} s in "
                                 f"{budget:.0f} s of wall time")
        progress(run.name, 1.0)
    finally:
        killed = graph.stop()
        if clock:
            clock.close()
    if killed:
        raise GraphError(f"{run.name}: node(s) {', '.join(killed)} did not stop on SIGINT")
    return finish_tentacle_run(run, partial, out_dir, duration + END_MARGIN_S)
