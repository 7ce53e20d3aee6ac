"""
The demo's report.md.

The demo's report.md: the project's bars checked, a table like Table 3.1 with numbers, one
overlay plot per experiment, the graph check beside its in-process twin.
"""


from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from tentacle_bringup import BENCH_CONTROLLERS
from tentacle_control.metrics import held_reference
from tentacle_control.references import parse_reference
from tentacle_model.outputs import write_text

from .bench_results import bench_series
from .campaign_plan import SCORE, TUNING_PARAMETERS, Experiment
from .model_evaluation import ACCURACY_BARS_PCT


def graph_check_lines(checks: list[dict]) -> list[str]:
    """
    Write the report's paragraph on the runs made both ways.

    The report's paragraph on the runs made both ways: the graph's figures beside the in-process
    twin's (the loop latency only the graph has).
    """
    if not checks:
        return []
    lines = ["The same run through the node graph, beside its in-process twin (the in-process "
             "loop must "
             "give the graph's metrics within noise):", "",
             "| run | path | RMSE after lead | load step recoveries (s) | peak °C | loop latency "
             "p50 / p99 (ms) | "
             "folder |", "|---|---|---|---|---|---|---|"]
    for check in checks:
        for path in ("graph", "in_process"):
            r = check[path]
            m = r["metrics"]
            recoveries = ", ".join(_fmt(event["recovery_s"],
                                        2) for event in m.get("disturbance", [])) or "–"
            latency = m.get("loop_latency") or {}
            latency_text = (f"{_fmt(latency.get('p50_ms'), 2)} / {_fmt(latency.get('p99_ms'), 2)}"
                            if path == "graph" else "–")
            lines.append(f"| {r['name']} {r['controller']} | {r['path']} | {_fmt(m[SCORE])} | "
                         f"{recoveries} | "
                         f"{_fmt(m['peak_temperature_c'], 1)} | {latency_text} | `{r['dir']}` |")
    return lines + [""]


def _fmt(value, digits: int = 4) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    return f"{value:.{digits}f}" if isinstance(value, float) else str(value)


def settling_spread(settling: list[float | None]) -> float | None:
    """Return max/min of a run's settling times; None unless two steps settled, none failed."""
    if len(settling) < 2 or any(s is None for s in settling):
        return None
    return max(settling) / max(min(settling), 1e-3)


def _settling_summary(settling: list[float | None]) -> tuple[str, str]:
    """('mean [max]' text, spread text) of a run's settling times."""
    if not settling:
        return "–", "–"
    done = [s for s in settling if s is not None]
    missing = len(settling) - len(done)
    if not done:
        return f"never ({missing})", "–"
    text = f"{np.mean(done):.2f} [{max(done):.2f}]" + (f", {missing} never" if missing else "")
    spread = settling_spread(settling)
    return text, (f"{spread:.2f}x" if spread is not None else ("–" if len(done) == 1 else "∞"))


def overlay_plot(out: Path, experiment: Experiment, controllers: list[str],
                 series: dict | None = None) -> str | None:
    """
    Plot all controllers of one experiment on one time-strain plot.

    All controllers of one experiment on one time-strain plot (like fig. 3.10-3.12), their
    tracking errors under it and their thermocouples; the runs' series from ``series`` where
    given, else read from their bags.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, ax_e, ax_t) = plt.subplots(3, 1, figsize=(9, 7.5), sharex=True,
                                         height_ratios=[3, 1.3, 1.3])
    reference_drawn = False
    for controller in controllers:
        s = (series or {}).get((experiment.name, controller))
        if s is None:
            bag = out / experiment.name / controller / "bag"
            if not bag.exists():
                continue
            s = bench_series(bag)
        t0 = s["reference_t"][0]
        if not reference_drawn:
            ax.step(s["reference_t"] - t0, s["reference"], where="post", color="black",
                    linestyle="--",
                    linewidth=1.0, label="reference")
            reference_drawn = True
        line, = ax.plot(s["strain_t"] - t0, s["strain"], linewidth=1.1, label=controller)
        error = s["strain"] - held_reference(s["strain_t"], s["reference_t"], s["reference"])
        ax_e.plot(s["strain_t"] - t0, error, linewidth=0.9, color=line.get_color(),
                  label=controller)
        ax_t.plot(s["temperature_t"] - t0, s["temperature"], linewidth=0.9, label=controller)
    if not reference_drawn:
        plt.close(fig)
        return None
    ax.set_ylabel("strain (eq. 2.18)")
    ax.set_title(experiment.title or experiment.name)
    ax.legend(loc="best")
    ax.grid(alpha=0.3)
    ax_e.axhline(0.0, color="black", linewidth=0.6)
    ax_e.set_ylabel("error (strain − ref.)")
    ax_e.grid(alpha=0.3)
    ax_t.set_ylabel("thermocouple (°C)")
    ax_t.set_xlabel("time (s)")
    ax_t.grid(alpha=0.3)
    # The reference's span: each bag runs on for a moment while its graph stops.
    ax_t.set_xlim(0.0, parse_reference(experiment.spec, lead_s=experiment.lead_s,
                                       hold_s=experiment.hold_s).duration_s)
    fig.tight_layout()
    name = f"{experiment.name}.png"
    fig.savefig(out / name, dpi=100)
    plt.close(fig)
    return name


def bar_checks(results: list[dict]) -> list[str]:
    """Return the project's bars, each with the numbers it was decided on."""
    by = {(r["name"], r["controller"]): r["metrics"] for r in results}
    lines = []
    for experiment in ("sine-120", "sine-120-2.0N", "sine-120-3.0N"):
        pid = by.get((experiment, "pid"))
        for controller in ("gs", "ffb"):
            other = by.get((experiment, controller))
            if pid is None or other is None:
                continue
            ratio = other[SCORE] / pid[SCORE]
            whole = other["rmse"] / pid["rmse"]
            lines.append(f"- {experiment}: {controller} RMSE {other[SCORE]:.4f} / PID "
                         f"{pid[SCORE]:.4f} = "
                         f"**{ratio:.2f}x** (bar <= 0.7x: {'met' if ratio <= 0.7 else 'missed'}; "
                         "over the whole run "
                         f"with the warm-up: {other['rmse']:.4f} / {pid['rmse']:.4f} = "
                         f"{whole:.2f}x)")
            split, pid_split = other.get("rmse_split_after_lead"), pid.get("rmse_split_after_lead")
            if split and pid_split and split["cooling_limited"] > split["rest"]:
                lines.append("  - most of it is cooling-limited (duty 0, strain still above the "
                             "reference: "
                             f"{100 * split['share']:.0f} % of the samples): "
                             f"{split['cooling_limited']:.4f} vs PID's "
                             f"{pid_split['cooling_limited']:.4f}; the rest {split['rest']:.4f} "
                             "vs PID's "
                             f"{pid_split['rest']:.4f} = {split['rest'] / pid_split['rest']:.2f}x")
    gs = by.get(("incremental", "gs"))
    if gs is not None:
        spread = settling_spread(gs["settling_time_s"])
        if spread is not None:
            lines.append(f"- incremental: gs settling spread {spread:.2f}x "
                         f"({', '.join(f'{s:.2f}' for s in gs['settling_time_s'])} s; bar <= 2x: "
                         f"{'met' if spread <= 2.0 else 'missed'})")
            heating = gs.get("heating_bound_s") or []
            if heating and heating[0] is not None:
                lines.append("  - its first step leaves saturated martensite: at full duty the "
                             "plant needs "
                             f"{heating[0]:.2f} s to reach the band from where gs held it (the "
                             "heating bound; gs "
                             f"takes {gs['settling_time_s'][0] / heating[0]:.2f}x that)")
        else:
            lines.append("- incremental: gs did not settle on every step "
                         f"({gs['settling_time_s']}); bar missed")
    for controller in BENCH_CONTROLLERS:
        down = by.get(("step-down", controller))
        if down is None or not down.get("cooling_bound_s"):
            continue
        settle, bound = down["settling_time_s"][0], down["cooling_bound_s"][0]
        if settle is None or bound is None:
            lines.append(f"- step-down: {controller} settling {settle}, cooling bound {bound}: "
                         "bar missed")
            continue
        ratio = settle / bound
        lines.append(f"- step-down: {controller} settles in {settle:.1f} s = **{ratio:.3f}x** the "
                     "cooling bound "
                     f"{bound:.1f} s (bar <= 1.15x: {'met' if ratio <= 1.15 else 'missed'})")
    overheats = sum(r["metrics"]["overheat_events"] for r in results)
    lines.append(f"- overheat events over all {len(results)} runs: **{overheats}** (bar: 0)")
    return lines


def timeline_checks(results: list[dict], identification: dict | None,
                    tentacle_runs: dict | None = None) -> list[dict]:
    """Every bag's timeline check of a demo: the bench runs, the FORC bags, the tentacle's runs."""
    return ([r["metrics"]["bag_timeline"] for r in results if "bag_timeline" in r["metrics"]]
            + ((identification or {}).get("bag_timelines") or [])
            + [m["bag_timeline"] for m in (tentacle_runs or {}).values() if "bag_timeline" in m])


def timeline_summary(checks: list[dict]) -> dict:
    """
    Sum up every bag's timeline check in one.

    Every bag's timeline check (``bags.timeline_check``) in one: how many, the largest duration
    deviation from its experiment's span, and what is wrong.
    """
    deviations = [abs(c["duration_s"] / c["expected_s"] - 1.0) * 100.0 for c in checks
                  if c["expected_s"]]
    return {"bags": len(checks),
            "earliest_start_s": min((c["start_s"] for c in checks), default=None),
            "max_duration_deviation_pct": round(max(deviations), 2) if deviations else None,
            "problems": [c["problem"] for c in checks if c["problem"]]}


def timeline_lines(summary: dict) -> list[str]:
    """Write the report's lines on the bags' timelines (every start after 2020, durations 1 %)."""
    if not summary["bags"]:
        return []
    met = not summary["problems"]
    lines = [f"- bags: {summary['bags']} read back; the earliest starts at "
             f"{time.strftime('%Y-%m-%d %H:%M:%S', time.gmtime(summary['earliest_start_s']))} "
             "UTC; the largest "
             "duration deviation from its experiment's span is "
             f"{summary['max_duration_deviation_pct']} % "
             f"(bar: a real start, within 1 %: {'met' if met else 'missed'})"]
    return lines + [f"  - {problem}" for problem in summary["problems"]]


def estimated_input_lines(results: list[dict], estimated: dict | None) -> list[str]:
    """
    Write the report's section on the estimated-input model.

    The report's section on the estimated-input model: its held-out scores, and gs and ffb with
    it beside the same runs with model.json (``estimated``: ``{"model": entry, "runs":
    [...]}``).
    """
    if not estimated:
        return []
    if "error" in estimated["model"]:
        return ["## The estimated-input model (`identify --input estimated`)", "",
                f"Not made: {estimated['model']['error']}.", ""]
    held_out = estimated["model"]["held_out"]
    cells = ", ".join(f"{name.replace('_', ' ')} {row['rmse_pct']:.2f} %" for name,
                      row in held_out["trajectories"].items())
    lines = ["## The estimated-input model (`identify --input estimated`)", "",
             f"`{estimated['model']['file']}`: the controllers' method on the wire temperature "
             "reconstructed from "
             "each FORC bag's thermocouple and /bench/power with the shipped thermal model (its "
             "lag and PWM pickup "
             f"taken off), on the same held-out loops at {held_out['load_n']:g} N fed that "
             f"estimate: {cells}. "
             "gs and ffb run with it below, fed the thermal observer's live estimate, beside "
             "their runs with "
             "`model.json` (in process; `benchmarks/rate_dependence.py` measures both inputs at "
             "every load).", "",
             "| controller | experiment | model input | path | RMSE after lead | estimated / "
             "thermocouple | "
             "settling (s) | overshoot max (%) | peak °C | overheat events |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    by = {(r["name"], r["controller"]): r for r in results}
    for run in estimated["runs"]:
        twin = by.get((run["name"], run["controller"]))
        for entry, kind in ((twin, "thermocouple"), (run, "estimated")):
            if entry is None:
                continue
            m = entry["metrics"]
            ratio = (f"{run['metrics'][SCORE] / twin['metrics'][SCORE]:.3f}x"
                     if kind == "estimated" and twin and twin["metrics"][SCORE] else "")
            settling = [x for x in m["settling_time_s"] if x is not None]
            overshoot = max(m["overshoot_pct"]) if m.get("overshoot_pct") else None
            lines.append(f"| {entry['controller']} | {entry['name']} | {kind} | "
                         f"{entry.get('path', 'graph')} | "
                         f"{_fmt(m[SCORE])} | {ratio} | "
                         f"{', '.join(f'{x:.2f}' for x in settling) or '–'} | "
                         f"{_fmt(overshoot, 1)} | {_fmt(m['peak_temperature_c'], 1)} | "
                         f"{m['overheat_events']} |")
    return lines + [""]


def write_report(out: Path, results: list[dict], identification: dict | None,
                 experiments: list[Experiment],
                 controllers: list[str], seconds: float, series: dict | None = None,
                 checks: list[dict] | None = None, estimated: dict | None = None) -> Path:
    """
    Write report.md (and summary.json) of ``results``.

    report.md (and summary.json) of ``results``; ``checks``: runs made again through the graph,
    each ``{"graph": entry, "in_process": its twin's}``, reported side by side; ``estimated``: the
    estimated-input model and its runs (``estimated_input_lines``).
    """
    def names(path: str) -> str:
        ran = [r for r in results if r.get("path", "graph") == path]
        if path == "graph":  # the checks: a run made both ways, named with its controller
            ran += [{"name": f"{c['graph']['name']} {c['graph']['controller']} (beside its "
                             "in-process twin, below)"}
                    for c in checks or []]
        return ", ".join(dict.fromkeys(r["name"] for r in ran)) or "none"
    lines = ["# Controller comparison on the virtual bench (thesis chapter 3, measured)", "",
             f"Generated by `./tentacle demo` in {seconds:.0f} s. Through the node graph "
             "(mock_driver faster than "
             "real time in lockstep with the controller, recorder, reference generator; "
             "preisach_server for ffb): "
             f"{names('graph')}. In process (`bench_inprocess`: the same plant, driver guard and "
             "controller loop "
             f"without DDS; ffb's model answers at once): {names('in-process')}. Every number "
             "below is recomputed "
             "from that run's bag.", ""]
    lines += graph_check_lines(checks or [])
    if identification is not None:
        loads = ", ".join(f"{x:g}" for x in identification["loads_n"])
        lines += [f"Models from FORC experiments at {loads} N ({identification['seconds']:.0f} s "
                  "of experiments "
                  "and identification, beside the runs that need no model). The controllers use "
                  f"the {identification['method']} model "
                  f"(`model.json`): gs and ffb were tuned on it.", ""]
        bars = ", ".join(f"{name} <= {bar:g}" for name, bar in ACCURACY_BARS_PCT.items())
        for method, entry in identification["models"].items():
            held_out = entry["held_out"]
            cells = ", ".join(f"{name.replace('_', ' ')} {row['rmse_pct']:.2f} %"
                              for name, row in held_out["trajectories"].items())
            role = " (identify's default)" if method == identification["default_method"] else ""
            lines += [f"- `{entry['file']}`, {method}{role}, on `evaluate-model`'s held-out loops "
                      "at "
                      f"{held_out['load_n']:g} N (RMSE in % of the stroke; bars: {bars}): "
                      f"{cells}; between "
                      f"loads: {entry.get('between_loads', '–')}"]
        lines += [""]
    lines += ["RMSE and max |e| are scored after each run's lead (the lead brings the plant from "
              "cold to the "
              "first level; metrics.json has the whole-run `rmse` too); settling is the time to "
              "stay within 2 % "
              "of the new level; steady-state error is the mean |e| over the last 20 % of each "
              "hold; the cooling "
              "and heating bounds are how fast the plant itself gets there at duty 0 or 100 %; "
              "compute time is "
              "the controller's wall time per control step (control law + heating cap; ffb's "
              "model query runs "
              "in preisach_server).", ""]
    timelines = timeline_summary(timeline_checks(results + [c["graph"] for c in checks or []]
                                                 + (estimated or {}).get("runs", []),
                                                 identification))
    lines += ["## The bars", ""] + bar_checks(results) + timeline_lines(timelines) + [""]
    lines += estimated_input_lines(results, estimated)
    lines += ["## Summary (like Table 3.1, with numbers)", "",
              "RMSE after the lead, at 2.5 N.", "",
              "| controller | tuning parameters | RMSE step-up | RMSE incremental | RMSE sine 120 "
              "s | "
              "RMSE sine 240 s | settling spread (incremental) | peak °C (all runs) | compute / "
              "step |",
              "|---|---|---|---|---|---|---|---|---|"]
    by = {(r["name"], r["controller"]): r for r in results}
    for controller in controllers:
        runs = [r for r in results if r["controller"] == controller]
        if not runs:
            continue

        def rmse(name: str) -> str:
            r = by.get((name, controller))
            return _fmt(r["metrics"][SCORE]) if r else "–"

        incremental = by.get(("incremental", controller))
        spread = _settling_summary(incremental["metrics"]["settling_time_s"])[1] if incremental \
            else "–"
        peak = max((r["metrics"]["peak_temperature_c"] or -math.inf) for r in runs)
        compute = [r["metrics"]["compute_time_us_median"] for r in runs
                   if "compute_time_us_median" in r["metrics"]]
        compute_text = f"{np.median(compute):.0f} µs" if compute else "–"
        parameters = TUNING_PARAMETERS[controller]
        lines.append(f"| {controller} | {len(parameters)} ({', '.join(parameters)}) | "
                     f"{rmse('step-up')} | "
                     f"{rmse('incremental')} | {rmse('sine-120')} | {rmse('sine-240')} | {spread} "
                     f"| {peak:.1f} | "
                     f"{compute_text} |")
    lines.append("")
    for experiment in experiments:
        runs = [by[(experiment.name, c)] for c in controllers if (experiment.name, c) in by]
        if not runs:
            continue
        lines += [f"## {experiment.title or experiment.name}", "",
                  f"`{experiment.spec}` at {experiment.load_n:g} N"
                  + (f", load profile `{experiment.load_profile}`" if experiment.load_profile
                     else "") + ".", ""]
        if experiment.load_profile:
            lines += ["| controller | RMSE after lead | load step | peak error | recovery (s) | "
                      "peak °C |",
                      "|---|---|---|---|---|---|"]
            for r in runs:
                m = r["metrics"]
                for event in m.get("disturbance", []):
                    lines.append(f"| {r['controller']} | {_fmt(m[SCORE])} | "
                                 f"{event['load_from_n']:g} -> "
                                 f"{event['load_to_n']:g} N at {event['time_s']:.0f} s | "
                                 f"{_fmt(event['peak_error'])} | "
                                 f"{_fmt(event['recovery_s'], 2)} | "
                                 f"{_fmt(m['peak_temperature_c'], 1)} |")
        else:
            lines += ["| controller | RMSE after lead [whole run] | max abs e after lead | "
                      "settling mean [max] (s) | "
                      "spread | overshoot max (%) | "
                      "steady-state e | cooling bound (s) | heating bound (s) | peak °C | cap "
                      "events | wall (s) |",
                      "|---|---|---|---|---|---|---|---|---|---|---|---|"]
            for r in runs:
                m = r["metrics"]
                settle, spread = _settling_summary(m["settling_time_s"])
                overshoot = max(m["overshoot_pct"]) if m["overshoot_pct"] else None
                steady = [x for x in m.get("steady_state_error", []) if x is not None]
                bounds = [b for b in m.get("cooling_bound_s", []) if b is not None]
                heating = [b for b in m.get("heating_bound_s", []) if b is not None]
                lines.append(f"| {r['controller']} | {_fmt(m[SCORE])} [{_fmt(m['rmse'])}] | "
                             f"{_fmt(m['max_abs_error_after_lead'], 3)} | {settle} | "
                             f"{spread} | {_fmt(overshoot, 1)} | "
                             f"{_fmt(float(np.mean(steady)) if steady else None)} | "
                             f"{', '.join(f'{b:.1f}' for b in bounds) or '–'} | "
                             f"{', '.join(f'{b:.2f}' for b in heating) or '–'} | "
                             f"{_fmt(m['peak_temperature_c'], 1)} | "
                             f"{m.get('cap_events', '–')} | {r['wall_s']:.0f} |")
        plot = overlay_plot(out, experiment, controllers, series)
        if plot:
            lines += ["", f"![{experiment.name}]({plot})"]
        lines.append("")
    path = write_text(out / "report.md", "\n".join(lines) + "\n")
    summary = {"experiments": results, "identification": identification,
               "bag_timelines": timelines,
               "graph_checks": checks or [], "estimated_input": estimated}
    write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    return path


# The quick demo runs every experiment in process and these again through the node graph, beside
# their in-process twins: ffb's load step is the fullest bench graph (mock_driver with the ODrive
# torque path, the controller, preisach_server, both reference generators, the recorder).
