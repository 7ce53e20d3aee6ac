"""
The bench loop on one host and split across two, side by side: latency and message loss.

    ./tentacle exec python benchmarks/two_hosts.py [--seconds 120] [--repeats 1] [--outage-s 2]
[--discovery static-peers] [--json]

Runs the same real-time bench experiment (bench_pid on a sine, 120 s period) twice (``--repeats``
times each, alternated: on 2 cores one run's p99 moves by 2x with the machine): every node
on this machine, then the driver on a ``bench`` host and the controller, reference generator
and recorder on a ``workstation`` host (network namespaces joined by a veth pair,
``tentacle_bringup.virtual_hosts``; needs root). Both runs record beside the driver too, so
that loss is counted the same way: samples the driver sent that the workstation's recorder
never got, commands the controller sent that never reached the driver's host. The latency is
the driver's: from its publish of a sample to the first command answering it arriving back,
over the whole run (its /diagnostics histogram), so over the veth it includes both crossings.

Bar: two-host p99 <= 1.5 x the one-host p99, nothing lost. ``--json`` prints one object
``{"one_host": {"p50_ms", "p99_ms", "lost", "rmse"}, "two_hosts": {...}, "bar_met", "outage"}``.

Then, unless ``--outage-s 0``, a pulled cable: a step held at 1.3 over the two hosts with the
veth down for that long; it prints the time from the link going down until every heater was at
0 at the driver (its command timeout is 0.5 s), whether a late command was applied, and how soon
the loop was back.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

from tentacle_experiments import BenchRun, LinkOutage, run_bench
from tentacle_bringup import DISCOVERY_MODES, VirtualHosts, unavailable_reason
from tentacle_control.references import parse_reference

P99_BAR = 1.5


def summary(metrics: dict) -> dict:
    link, latency = metrics["hosts"], metrics["hosts"]["loop_latency"]
    return {"p50_ms": latency["p50_ms"], "p99_ms": latency["p99_ms"],
            "latency_samples": latency["samples"],
            "lost": link["samples_lost"] + link["commands_lost"],
            "samples_lost": link["samples_lost"],
            "commands_lost": link["commands_lost"], "samples": link["samples_sent"],
            "commands": link["commands_sent"], "rmse": round(metrics["rmse"], 5)}


def combined(runs: list[dict]) -> dict:
    """
    Combine several runs of one kind.

    Several runs of one kind: the medians of their p50, p99 and RMSE, the sums of their counts,
    and every run's p99.
    """
    out = {key: round(float(np.median([r[key] for r in runs])), 5 if key == "rmse" else 2)
           for key in ("p50_ms", "p99_ms", "rmse")}
    out.update({key: sum(r[key] for r in runs)
                for key in ("latency_samples", "lost", "samples_lost", "commands_lost", "samples",
                            "commands")})
    out["p99_each_ms"] = [r["p99_ms"] for r in runs]
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--seconds", type=float, default=120.0,
                        help="the sine's span after a 10 s lead (s)")
    parser.add_argument("--discovery", choices=[m for m in DISCOVERY_MODES if m != "localhost"],
                        default="static-peers")
    parser.add_argument("--json", action="store_true", help="one JSON object instead of the table")
    parser.add_argument("--outage-s", type=float, default=2.0,
                        help="link down this long in a third run (0: none)")
    parser.add_argument("--repeats", type=int, default=1,
                        help="one-host and two-host runs, alternated; the bar compares their "
                             "median p99")
    args = parser.parse_args()
    if not 10.0 <= args.seconds <= 3600.0:
        parser.error("--seconds must lie in 10..3600")
    if not 0.0 <= args.outage_s <= 10.0:
        parser.error("--outage-s must lie in 0..10")
    if not 1 <= args.repeats <= 20:
        parser.error("--repeats must lie in 1..20")
    reason = unavailable_reason()
    if reason is not None:
        print(f"two_hosts: cannot make two virtual hosts here: {reason}", file=sys.stderr)
        return 2
    reference = parse_reference("sine:1.25:0.2:120", lead_s=10.0, hold_s=args.seconds)
    run = BenchRun("two-hosts", reference, rate_factor=1.0)
    ones, twos = [], []
    with tempfile.TemporaryDirectory() as scratch:
        for k in range(args.repeats):  # alternated, so that a slow spell of the machine hits both
            ones.append(summary(run_bench(run, Path(scratch) / f"one{k}", driver_side_bag=True)))
            with VirtualHosts(args.discovery) as hosts:
                twos.append(summary(run_bench(run, Path(scratch) / f"two{k}", hosts=hosts)))
        outage = None
        if args.outage_s > 0.0:
            step = BenchRun("pulled-cable",
                            parse_reference("step:1.0:1.3", lead_s=8.0, hold_s=12.0),
                            rate_factor=1.0)
            with VirtualHosts(args.discovery) as hosts:
                outage = run_bench(step, Path(scratch) / "outage", hosts=hosts,
                                   outage=LinkOutage(at_s=13.0, length_s=args.outage_s))["outage"]
    result = {"one_host": combined(ones), "two_hosts": combined(twos)}
    ratio = result["two_hosts"]["p99_ms"] / result["one_host"]["p99_ms"]
    result["p99_ratio"] = round(ratio, 3)
    result["bar_met"] = ratio <= P99_BAR and result["one_host"]["lost"] == 0 \
        and result["two_hosts"]["lost"] == 0
    if outage is not None:
        result["outage"] = {key: outage.get(key) for key in ("time_to_safe_ms",
                                                             "safe_after_last_command_ms",
                                                             "heater_on_at_outage",
                                                             "late_commands", "stale_refused",
                                                             "heater_on_from_late",
                                                             "resumed_after_s")}
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"bench_pid on sine:1.25:0.2:120 for {args.seconds:g} s in real time, {args.repeats} "
          "run(s) of each "
          f"(medians); two hosts: {args.discovery}")
    print(f"  {'':<26}{'one host':>12}{'two hosts':>12}")
    rows = [("loop latency p50 (ms)", "p50_ms"), ("loop latency p99 (ms)", "p99_ms"),
            ("samples sent", "samples"), ("samples lost", "samples_lost"),
            ("commands sent", "commands"), ("commands lost", "commands_lost"),
            ("tracking RMSE", "rmse")]
    for label, key in rows:
        print(f"  {label:<26}{result['one_host'][key]:>12}{result['two_hosts'][key]:>12}")
    if args.repeats > 1:
        print(f"  p99 of each run (ms): one host {result['one_host']['p99_each_ms']}, "
              f"two hosts {result['two_hosts']['p99_each_ms']}")
    print(f"p99 two hosts / one host = {ratio:.2f} (bar <= {P99_BAR:g}), lost "
          f"{result['two_hosts']['lost']}: "
          f"bar {'met' if result['bar_met'] else 'missed'}")
    if outage is not None:
        o = result["outage"]
        print(f"link down {args.outage_s:g} s at 13 s (heater on then: "
              f"{o['heater_on_at_outage']}): every heater at 0 "
              f"{o['time_to_safe_ms']} ms after the link went down "
              f"({o['safe_after_last_command_ms']} ms after the "
              f"last command that got through); {o['late_commands']} late command(s), "
              f"{o['stale_refused']} refused "
              f"as stale, a heater on from them: {o['heater_on_from_late']}; loop back "
              f"{o['resumed_after_s']} s "
              "after the link")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
