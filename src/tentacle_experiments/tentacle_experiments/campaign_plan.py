"""
The demo's campaign, as data.

The demo's campaign, as data: the identification loads, the thesis's bench experiments
(§3.4.2) and which controller runs which, and the parameters each controller asks a user to tune.
"""


from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from tentacle_control.references import parse_reference

from .bench_results import BenchRun

IDENTIFICATION_LOADS = (2.0, 2.5, 3.0)
BENCH_LOAD_N = 2.5   # the experiments' load unless one says otherwise
# The bench controllers' model: identify's default (least squares, the better predictor), on which
# gs and ffb are tuned; were it another, identify's default would be identified and scored beside
# it.
CONTROLLER_MODEL_METHOD = "least-squares"
# the comparison's RMSE: tracking, not the warm-up from cold (see metrics)
SCORE = "rmse_after_lead"
# Every parameter a user tunes (the thesis's Table 3.1 counts them as effort).
TUNING_PARAMETERS = {
    "pid": ["p", "i", "d"],
    "gs": ["p", "i", "d", "slope_reference", "gain_min", "gain_max", "standby_margin_c",
           "standby_gain",
           "falling_lead_s"],
    "ffb": ["strain_p", "strain_i", "temperature_p", "temperature_i", "feedback_window_c",
            "bias_time_constant_s", "preview_s", "falling_lead_s", "falling_lead_excess_k"],
}


@dataclass(frozen=True)
class Experiment:
    name: str
    spec: str
    lead_s: float
    hold_s: float
    load_n: float = BENCH_LOAD_N
    load_profile: str | None = None
    title: str = ""


EXPERIMENTS = (
    Experiment("step-up", "step:1.0:1.5", 30.0, 30.0, title="step-up 1.0 -> 1.5"),
    Experiment("step-down", "step:1.5:1.0", 30.0, 60.0, title="step-down 1.5 -> 1.0"),
    Experiment("incremental", "steps:0.9:1.5:0.1", 20.0, 25.0,
               title="incremental steps 0.9 -> 1.5"),
    Experiment("sine-120", "sine:1.25:0.25:120", 20.0, 240.0, title="sine 1/120 Hz"),
    Experiment("sine-240", "sine:1.25:0.25:240", 20.0, 240.0, title="sine 1/240 Hz (one period)"),
    Experiment("sine-120-2.0N", "sine:1.25:0.25:120", 20.0, 240.0, load_n=2.0,
               title="sine 1/120 Hz at 2.0 N"),
    Experiment("sine-120-3.0N", "sine:1.25:0.25:120", 20.0, 240.0, load_n=3.0,
               title="sine 1/120 Hz at 3.0 N"),
    Experiment("disturbance", "levels:1.25:1.25:1.25", 20.0, 60.0,
               load_profile="levels:2.5:3.0:2.5",
               title="hold 1.25, load 2.5 -> 3.0 -> 2.5 N (ODrive torque)"),
)


def plan_runs(experiments: list[Experiment],
              controllers: list[str]) -> list[tuple[Experiment, str]]:
    """Every (experiment, controller) in the order the report and "run k of N" number them."""
    return [(experiment, controller) for experiment in experiments for controller in controllers]


def bench_run(experiment: Experiment, controller: str, *, model_file: Path | None,
              rate_factor: float,
              params_file: Path | None, ambient_c: float | None,
              lockstep_wait_s: float) -> BenchRun:
    reference = parse_reference(experiment.spec, lead_s=experiment.lead_s,
                                hold_s=experiment.hold_s)
    return BenchRun(f"{experiment.name}_{controller}", reference, controller, experiment.load_n,
                    ambient_c,
                    rate_factor, params_file,
                    model_file=model_file if controller != "pid" else None,
                    lockstep_wait_s=lockstep_wait_s, load_profile=experiment.load_profile)


QUICK_GRAPH_RUNS = (("disturbance", "ffb"),)
GRAPH_CHECK_SUFFIX = "-graph"  # a check run's folder: <experiment>/<controller>-graph
