"""The bench loop on one host and split across two, side by side: latency and message loss.

    ./tentacle exec python benchmarks/two_hosts.py [--seconds 120] [--discovery static-peers] [--json]

Runs the same real-time bench experiment (bench_pid on a sine, 120 s period) twice: every node
on this machine, then the driver on a ``bench`` host and the controller, reference generator
and recorder on a ``workstation`` host (network namespaces joined by a veth pair,
``tentacle_bringup.virtual_hosts``; needs root). Both runs record beside the driver too, so
that loss is counted the same way: samples the driver sent that the workstation's recorder
never got, commands the controller sent that never reached the driver's host. The latency is
the driver's: from its publish of a sample to the first command answering it arriving back,
over the whole run (its /diagnostics histogram), so over the veth it includes both crossings.

Bar: two-host p99 <= 1.5 x the one-host p99, nothing lost. ``--json`` prints one object
``{"one_host": {"p50_ms", "p99_ms", "lost", "rmse"}, "two_hosts": {...}, "bar_met"}``.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

from tentacle_bringup.bench_experiment import BenchRun, run_bench
from tentacle_bringup.virtual_hosts import DISCOVERY_MODES, VirtualHosts, unavailable_reason
from tentacle_control.references import parse_reference

P99_BAR = 1.5


def summary(metrics: dict) -> dict:
    link, latency = metrics["hosts"], metrics["hosts"]["loop_latency"]
    return {"p50_ms": latency["p50_ms"], "p99_ms": latency["p99_ms"], "latency_samples": latency["samples"],
            "lost": link["samples_lost"] + link["commands_lost"], "samples_lost": link["samples_lost"],
            "commands_lost": link["commands_lost"], "samples": link["samples_sent"],
            "commands": link["commands_sent"], "rmse": round(metrics["rmse"], 5)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=120.0, help="the sine's span after a 10 s lead (s)")
    parser.add_argument("--discovery", choices=[m for m in DISCOVERY_MODES if m != "localhost"],
                        default="static-peers")
    parser.add_argument("--json", action="store_true", help="one JSON object instead of the table")
    args = parser.parse_args()
    if not 10.0 <= args.seconds <= 3600.0:
        parser.error("--seconds must lie in 10..3600")
    reason = unavailable_reason()
    if reason is not None:
        print(f"two_hosts: cannot make two virtual hosts here: {reason}", file=sys.stderr)
        return 2
    reference = parse_reference("sine:1.25:0.2:120", lead_s=10.0, hold_s=args.seconds)
    run = BenchRun("two-hosts", reference, rate_factor=1.0)
    with tempfile.TemporaryDirectory() as scratch:
        one = run_bench(run, Path(scratch) / "one", driver_side_bag=True)
        with VirtualHosts(args.discovery) as hosts:
            two = run_bench(run, Path(scratch) / "two", hosts=hosts)
    result = {"one_host": summary(one), "two_hosts": summary(two)}
    ratio = result["two_hosts"]["p99_ms"] / result["one_host"]["p99_ms"]
    result["p99_ratio"] = round(ratio, 3)
    result["bar_met"] = ratio <= P99_BAR and result["one_host"]["lost"] == 0 and result["two_hosts"]["lost"] == 0
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"bench_pid on sine:1.25:0.2:120 for {args.seconds:g} s in real time; two hosts: {args.discovery}")
    print(f"  {'':<26}{'one host':>12}{'two hosts':>12}")
    rows = [("loop latency p50 (ms)", "p50_ms"), ("loop latency p99 (ms)", "p99_ms"),
            ("samples sent", "samples"), ("samples lost", "samples_lost"),
            ("commands sent", "commands"), ("commands lost", "commands_lost"), ("tracking RMSE", "rmse")]
    for label, key in rows:
        print(f"  {label:<26}{result['one_host'][key]:>12}{result['two_hosts'][key]:>12}")
    print(f"p99 two hosts / one host = {ratio:.2f} (bar <= {P99_BAR:g}), lost {result['two_hosts']['lost']}: "
          f"bar {'met' if result['bar_met'] else 'missed'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
