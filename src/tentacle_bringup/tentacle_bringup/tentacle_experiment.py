"""One tentacle experiment through the real node graph (thesis §4.3), and its report.

mock_driver (tentacle profile) + six axis_controller processes + reference_generator +
recorder run over DDS; then the bag is read back and metrics.json, a plot of every axis
(figs. 4.5–4.9, H.1–H.3) and the tip's path from forward kinematics are written. Scores
(RMSE, settling, overshoot) count from the end of the reference's lead, so that the
start-up from cold springs (where 0° is unstable) is not mistaken for tracking.
"""

from __future__ import annotations

import json
import math
import time
from concurrent.futures import Executor, Future
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from tentacle_bag import read_bag, timeline_check
from tentacle_control.metrics import held_reference, tentacle_metrics
from tentacle_control.tentacle_references import AXES, TentacleReference
from tentacle_model import topics
from tentacle_model.outputs import write_text
from tentacle_model.tentacle import load_tentacle_params, tip_positions_m

from .bench_experiment import (END_MARGIN_S, finish_partial, loop_niceness, share_config,
                               start_partial)
from .graphs import TENTACLE_CONFIG, TENTACLE_CONTROLLERS, by_role, tentacle_graph
from .processes import Graph, GraphError, NodeSpec, free_domain_id
from .progress import progress, run_of
from .sim_clock import SimClock

# Every tentacle run holds its first reference this long, not scored: the springs heat from
# ambient to K_ff's steady temperature (a few of the wires' ~20 s time constants). Shorter,
# the first step starts from springs still warming, its integrators wound against the stop.
LEAD_S = 120.0
LATENCY_BAR_P99_MS = 5.0


@dataclass(frozen=True)
class TentacleRun:
    name: str
    reference: TentacleReference
    controller: str = "pid"
    rate_factor: float = 2.0
    plant_params: Path | None = None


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


def finish_tentacle_run(run: TentacleRun, partial: Path, out_dir: Path, expected_s: float,
                        extra: dict | None = None, how: str = "") -> dict:
    """A recorded run's metrics (from ``partial/bag``, whose span should be ``expected_s``, plus
    ``extra``), metrics.json and plots; ``partial`` becomes ``out_dir``. ``how`` tags the titles."""
    bag_dir = partial / "bag"
    series = tentacle_series(bag_dir)
    metrics = tentacle_metrics(series, run.reference)
    metrics["controller"] = run.controller
    metrics["reference"] = run.reference.spec
    metrics["bag_timeline"] = timeline_check(bag_dir, expected_s)
    metrics.update(extra or {})
    write_text(partial / "metrics.json", json.dumps(metrics, indent=2) + "\n")
    section_m = load_tentacle_params(run.plant_params).sections.length_m
    plot_tentacle(series, run.reference, partial / f"{run.name}.png",
                  f"{run.name}: {run.controller}{how}, {run.reference.spec}")
    plot_tip(series, section_m, run.reference.lead_s, partial / f"{run.name}_tip.png",
             f"{run.name}: tip path ({run.controller}{how})")
    finish_partial(partial, out_dir)
    return metrics


def tentacle_series(bag_dir: Path) -> dict:
    """Joint angles, each axis's reference (from its status: what each control step used), the
    commands' senders and the mock driver's last diagnostics, from a tentacle bag (times in s)."""
    status_topics = [topics.axis_status_topic(a) for a in AXES]
    data = read_bag(bag_dir, [topics.JOINT_STATES, topics.DIAGNOSTICS, topics.DUTY_CYCLE, *status_topics],
                    required=[topics.JOINT_STATES, *status_topics])
    joints = data[topics.JOINT_STATES]
    out: dict = {"t": joints.time_s}
    names = list(joints.messages[0].name) if joints.messages else list(AXES)
    positions = np.array([list(m.position) for m in joints.messages])
    out["angles"] = positions[:, [names.index(a) for a in AXES]] if len(positions) else np.zeros((0, 6))
    out["status"] = {}
    for axis, topic in zip(AXES, status_topics):
        s = data[topic]
        out["status"][axis] = {"t": s.time_s, "reference": np.array([m.reference for m in s.messages]),
                               "duty_a": np.array([m.duty_a for m in s.messages]),
                               "duty_b": np.array([m.duty_b for m in s.messages])}
    # Who really commanded: each controller names itself (DutyCycle.sender; bags from before it, frame_id).
    commands = data[topics.DUTY_CYCLE].messages if topics.DUTY_CYCLE in data else []
    out["senders"] = sorted({getattr(m, "sender", "") or m.header.frame_id for m in commands})
    diagnostics: dict[str, str] = {}
    for message in data[topics.DIAGNOSTICS].messages if topics.DIAGNOSTICS in data else []:
        for status in message.status:
            if status.name.startswith("mock_driver"):
                diagnostics = {kv.key: kv.value for kv in status.values}
    out["diagnostics"] = diagnostics
    return out


def plot_tentacle(series: dict, reference: TentacleReference, png: Path, title: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t0 = min(float(series["status"][a]["t"][0]) for a in AXES)
    fig, axes = plt.subplots(3, 2, figsize=(11, 8), sharex=True)
    for k, axis in enumerate(AXES):
        ax = axes[k // 2][k % 2]
        st = series["status"][axis]
        ax.step(st["t"] - t0, np.degrees(st["reference"]), where="post", color="tab:red", linestyle="--",
                label="reference")
        ax.plot(series["t"] - t0, np.degrees(series["angles"][:, k]), color="black", linewidth=0.9,
                label="measured (Hall)")
        ax.axvline(reference.lead_s, color="gray", linewidth=0.6, linestyle=":")
        ax.set_ylabel(f"{axis} (°)")
        ax.grid(alpha=0.3)
    axes[0][0].legend(loc="best", fontsize=8)
    axes[2][0].set_xlabel("time (s)")
    axes[2][1].set_xlabel("time (s)")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(png, dpi=100)
    plt.close(fig)


def plot_tip(series: dict, section_m: float, lead_s: float, png: Path, title: str) -> None:
    """Top view of the tip (forward kinematics) after the lead; the start-up in light grey."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    measured = tip_positions_m(series["angles"], section_m) * 1e3
    t = series["t"]
    start = min(float(series["status"][a]["t"][0]) for a in AXES) + lead_s
    scored = t >= start
    reference = np.column_stack([held_reference(t, series["status"][a]["t"], series["status"][a]["reference"]) for a in AXES])
    valid = np.all(np.isfinite(reference), axis=1) & scored
    wanted = tip_positions_m(reference[valid], section_m) * 1e3
    fig, ax = plt.subplots(figsize=(5.5, 5.5))
    ax.plot(measured[~scored, 0], measured[~scored, 1], color="0.85", linewidth=0.6, label="start-up (lead)")
    ax.plot(wanted[:, 0], wanted[:, 1], color="tab:red", linestyle="--", label="reference")
    ax.plot(measured[scored, 0], measured[scored, 1], color="black", linewidth=0.8, label="measured")
    if scored.any():  # frame the scored motion, not the start-up's excursions
        both = np.vstack([measured[scored, :2], wanted[:, :2]])
        centre, half = both.mean(axis=0), max(float(np.ptp(both, axis=0).max()) * 0.65, 5.0)
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_xlabel("tip x (mm)")
    ax.set_ylabel("tip y (mm)")
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(png, dpi=100)
    plt.close(fig)


def demo_runs(out: Path, rate_factor: float = 1.0) -> tuple[TentacleReference, dict[str, tuple[TentacleRun, Path]]]:
    """The demo's chapter-4 runs: the cone of the bar (20°, 1/60 Hz, one period after the
    ``LEAD_S`` lead) under each of ``TENTACLE_CONTROLLERS``, by controller: (run, its folder)."""
    from tentacle_control.tentacle_references import parse_tentacle_reference

    reference = parse_tentacle_reference("conical:20:60", lead_s=LEAD_S, hold_s=60.0)
    return reference, {controller: (TentacleRun(f"tentacle-cone-{controller}", reference, controller, rate_factor),
                                    out / "tentacle" / f"tentacle-cone-{controller}")
                       for controller in TENTACLE_CONTROLLERS}


def submit_tentacle_demo(pool: Executor, out: Path) -> dict[str, Future]:
    """The demo's tentacle runs in process (``tentacle_inprocess``), into ``pool``: by controller."""
    from .tentacle_inprocess import record_tentacle_in_process

    return {controller: pool.submit(record_tentacle_in_process, *job)
            for controller, job in demo_runs(out)[1].items()}


def finish_tentacle_demo(jobs: dict[str, Future]) -> dict[str, dict]:
    """``submit_tentacle_demo``'s runs, waited for: their metrics by controller."""
    return {controller: job.result() for controller, job in jobs.items()}


def run_tentacle_demo(out: Path, rate_factor: float = 1.0, *, runs: dict[str, dict] | None = None) -> dict:
    """The demo's chapter-4 part (``demo_runs``); appends its section to ``out/report.md`` and
    returns the results for summary.json. ``runs``: the in-process runs' metrics
    (``submit_tentacle_demo``), else both run through the graph here.

    Through the graph it runs in real time, as on the hardware: the loop latency is wall time,
    and faster than real time the 2 cores carry that many times the messages, which shows in the
    latency (benchmarks/loop_latency.py measures both). In process: the same bag, metrics and
    plots, but no latency."""
    reference, planned = demo_runs(out, rate_factor)
    results = runs
    if results is None:
        results = {}
        for k, (controller, job) in enumerate(planned.items(), 1):
            with run_of(k, len(planned)):
                results[controller] = run_tentacle(*job)
    return tentacle_section(out, reference, results, None if runs is not None else rate_factor)


def _ms(value: float) -> str:
    return f"{value:.2f}" if math.isfinite(value) else "–"


def tentacle_section(out: Path, reference: TentacleReference, results: dict, rate_factor: float | None) -> dict:
    """The tentacle's section of ``out/report.md`` (``rate_factor`` None: in process) and its summary entry."""
    pid, recommended = results["pid"], results["recommended"]
    ratio = recommended["mean_rmse_deg_x1y1x2y2"] / pid["mean_rmse_deg_x1y1x2y2"]
    how = ("in process (plant, virtual firmware and the six axis loops of axis_controller, no DDS; "
           "`--full` runs it through the graph in real time)" if rate_factor is None else
           f"on the virtual tentacle: mock_driver, six axis_controller processes, reference generator and recorder "
           f"over DDS, {rate_factor:g}x real time")
    lines = ["", "## The tentacle (thesis chapter 4)", "",
             f"`conical:20:60` (eq. 4.5, one period after a {LEAD_S:g} s lead, scored after the lead) {how}.", ""]
    if rate_factor is not None:
        worst_p99 = max(m["latency_ms"]["p99"] for m in results.values())
        lines.append(f"- loop latency p99 (joint_states publish -> the first command answering it, back at the "
                     f"driver): worst {worst_p99:.2f} ms (bar <= {LATENCY_BAR_P99_MS:g} ms: "
                     f"{'met' if worst_p99 <= LATENCY_BAR_P99_MS else 'missed'}"
                     f"{'' if rate_factor == 1.0 else '; measured faster than real time'})")
    lines += [
             f"- recommended / pid mean RMSE over x1 y1 x2 y2: {recommended['mean_rmse_deg_x1y1x2y2']:.3f}° / "
             f"{pid['mean_rmse_deg_x1y1x2y2']:.3f}° = **{ratio:.2f}x** (bar <= 0.7x: {'met' if ratio <= 0.7 else 'missed'})",
             "", "| controller | " + " | ".join(f"RMSE {a} (°)" for a in AXES) +
             " | loop latency p50 / p99 (ms) | overheat events | MOSFET-limit events |",
             "|---|" + "---|" * (len(AXES) + 3)]
    for controller, m in results.items():
        lines.append(f"| {controller} | " + " | ".join(f"{m['axes'][a]['rmse_deg']:.2f}" for a in AXES)
                     + f" | {_ms(m['latency_ms']['p50'])} / {_ms(m['latency_ms']['p99'])} | {m['overheat_events']} | "
                       f"{m['mosfet_limit_events']} |")
    lines.append("")
    for controller in TENTACLE_CONTROLLERS:
        name = f"tentacle-cone-{controller}"
        lines += [f"![{name}](tentacle/{name}/{name}.png)", f"![{name} tip](tentacle/{name}/{name}_tip.png)", ""]
    with (out / "report.md").open("a") as report:
        report.write("\n".join(lines) + "\n")
    return {"reference": reference.spec, "rate_factor": rate_factor, "ratio_recommended_to_pid": ratio,
            "runs": results}
