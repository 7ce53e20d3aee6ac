"""
Thesis chapter 3 end to end: identify the model, run every controller, write report.md.

1. FORC experiments at each identification load on the virtual bench -> bags ->
   the dual Preisach model (``identification.identify``), as §3.2-3.3;
2. every controller (pid, gs, ffb) on the thesis's experiments (§3.4.2: step-up,
   step-down, incremental steps, sines of 120 s and 240 s at 2.5 N), the 120 s sine at
   the other loads with the same gains, and a load step through the ODrive torque path
   while holding a strain: every run in process (``bench_inprocess``) and ffb's load step
   through the node graph as well (``run_bench``), or with ``full`` every run through the graph;
3. ``report.md``: a table like Table 3.1 with numbers (RMSE, settling, overshoot,
   steady-state error, peak temperature, tuning parameters, compute time per step),
   the project's bars checked, and one overlay plot per experiment.
"""


from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from tentacle_bag import set_aside, timeline_check
from tentacle_model.bench import BenchParams, load_bench_params
from tentacle_model.hysteresis import ModelError, PreisachModel
from tentacle_model.identification import IdentificationError
from tentacle_model.outputs import write_text
from tentacle_model.thermal import ThermalModelError

from .bench_graph_run import run_bench
from .bench_results import BenchRun
from .campaign_plan import (BENCH_LOAD_N, CONTROLLER_MODEL_METHOD,
                            GRAPH_CHECK_SUFFIX, IDENTIFICATION_LOADS,
                            QUICK_GRAPH_RUNS, Experiment, bench_run, plan_runs)
from .campaign_report import write_report
from .model_evaluation import evaluate, trajectories
from .progress import progress, run_of


def record_forc_bag(bag: Path, params_file: Path | None, load: float, ambient_c: float | None
                    ) -> tuple[str, dict, dict]:
    """
    Record ``./tentacle experiment forc`` at ``load`` into ``bag`` and read it back.

    `./tentacle experiment forc` at ``load`` into ``bag`` (an older one set aside), then the bag
    read back for identification; returns its path, its timeline check and ``read_histories``'
    by-load series (a worker of the demo's pool reads the bag it has just recorded).
    """
    from .bag_identification import read_histories
    from .identification_programs import run_experiment

    if bag.exists():
        set_aside(bag)
    result = run_experiment("forc",
                            load_bench_params(params_file, load_n=load, ambient_c=ambient_c), bag)
    by_load, _ = read_histories([str(bag)])
    return str(bag), timeline_check(bag, result.duration_s), by_load


def pool_workers() -> int:
    """Return the demo's worker processes: two, on the 2 cores it is written for."""
    return max(1, min(2, os.cpu_count() or 1))


@dataclass
class Identification:
    """
    The demo's identification under way in a pool.

    The demo's identification under way in a pool: the FORC bags (recorded and read back in
    workers), and the held-out trajectories (they need the plant, not the model).
    """

    out: Path
    plant: BenchParams
    forc: list[Future]
    programs: Future
    started: float
    # the estimated-input model's entry (``_identified_on_estimate``)
    estimated: Future | None = None

    @classmethod
    def start(cls, pool: Executor, out: Path, params_file: Path | None,
              ambient_c: float | None) -> Identification:
        plant = load_bench_params(params_file, load_n=BENCH_LOAD_N, ambient_c=ambient_c)
        forc = [pool.submit(record_forc_bag, out / f"forc_{load:g}N", params_file, load, ambient_c)
                for load in IDENTIFICATION_LOADS]
        return cls(out, plant, forc, pool.submit(trajectories, plant), time.monotonic())

    def fit(self, pool: Executor) -> tuple[Path, Callable[[], dict]]:
        """
        Fit the controllers' model once every FORC bag is read.

        The controllers' model (``CONTROLLER_MODEL_METHOD``) -> out/model.json and, when it
        differs, identify's default -> out/model_<method>.json, fitted here once every FORC bag is
        read; their held-out scoring goes to ``pool``. Returns model.json and a call that waits
        for the scores and gives the report's identification entry.
        """
        from .bag_identification import (DEFAULT_METHOD, identify_histories,
                                         load_interpolation_summary)

        bags, timelines, by_load = [], [], {}
        for job in self.forc:  # in IDENTIFICATION_LOADS order, as the bags were named
            bag, timeline, histories = job.result()
            bags.append(bag)
            timelines.append(timeline)
            for load, items in histories.items():
                by_load.setdefault(load, []).extend(items)
        programs = self.programs.result()
        scoring = {}
        for method in dict.fromkeys((CONTROLLER_MODEL_METHOD, DEFAULT_METHOD)):
            model = identify_histories(by_load, bags, method)
            path = self.out / ("model.json" if method == CONTROLLER_MODEL_METHOD
                               else f"model_{method.replace('-', '_')}.json")
            model.save(path)
            scoring[method] = (path.name, load_interpolation_summary(model),
                               pool.submit(_held_out, model, self.plant, programs))
        fitted_s = time.monotonic() - self.started
        # Before the runs that need a model: it fits in one worker while the other runs them.
        self.estimated = pool.submit(_identified_on_estimate, bags,
                                     self.out / ESTIMATED_MODEL_FILE, self.plant,
                                     programs)

        def summary() -> dict:
            models = {method: {"file": name, "held_out": job.result(), "between_loads": between}
                      for method, (name, between, job) in scoring.items()}
            return {"bags": bags, "bag_timelines": timelines,
                    "loads_n": list(IDENTIFICATION_LOADS),
                    "seconds": round(fitted_s, 1), "method": CONTROLLER_MODEL_METHOD,
                    "default_method": DEFAULT_METHOD, "models": models}
        return self.out / "model.json", summary


def _held_out(model: PreisachModel, plant: BenchParams, programs: dict) -> dict:
    """Score ``model`` with ``evaluate`` (a pool job: the traces stay in the worker)."""
    return evaluate(model, plant, programs=programs)[0]


# Issue 21's comparison: the controllers' model identified again on the wire temperature the
# thermal model estimates (identify --input estimated), and gs and ffb run with it, fed the
# observer's estimate, on the thesis's overshoot case and the 120 s sine, beside their runs
# with model.json. In process, in quick and full demos alike: it compares models, not paths.
ESTIMATED_MODEL_FILE = "model_estimated.json"
ESTIMATED_INPUT_RUNS = (("step-up", "gs"), ("step-up", "ffb"), ("sine-120", "gs"),
                        ("sine-120", "ffb"))
ESTIMATED_SUFFIX = "-estimated"  # a run's folder: <experiment>/<controller>-estimated


def _identified_on_estimate(bags: list[str], path: Path, plant: BenchParams,
                            programs: dict) -> dict:
    """
    Identify ``CONTROLLER_MODEL_METHOD`` on the estimated input and score it held out.

    ``CONTROLLER_MODEL_METHOD`` on the estimated input -> ``path``, and its held-out scores (fed
    the same estimate); a pool job, so it reads the bags in its own process.
    """
    from .bag_identification import identify, load_interpolation_summary

    model = identify(bags, CONTROLLER_MODEL_METHOD, input_kind="estimated", workers=1)
    model.save(path)
    return {"file": path.name, "held_out": _held_out(model, plant, programs),
            "between_loads": load_interpolation_summary(model)}


def submit_in_process(pool: Executor, out: Path, plan: list[tuple[Experiment, str]],
                      chosen: list[tuple[Experiment, str]], suffix: str = "", **run_options
                      ) -> dict[tuple[str, str], Future]:
    """
    Submit the ``chosen`` runs of ``plan`` into ``pool``, in process.

    The ``chosen`` runs of ``plan`` into ``pool`` (``bench_inprocess``), into
    ``<experiment>/<controller><suffix>``; each future gives its summary entry. With a ``suffix``
    the runs are numbered among ``chosen``, as extra runs.
    """
    index = (lambda key: chosen.index(key) + 1) if suffix else (lambda key: plan.index(key) + 1)
    count = len(chosen) if suffix else len(plan)
    return {(experiment.name, controller): pool.submit(
        _timed_in_process, experiment, controller,
        bench_run(experiment, controller, **run_options),
        out / experiment.name / f"{controller}{suffix}", index((experiment, controller)),
        count, suffix)
        for experiment, controller in chosen}


def run_through_graph(out: Path, plan: list[tuple[Experiment, str]],
                      chosen: list[tuple[Experiment, str]],
                      series: dict | None, suffix: str = "",
                      **run_options) -> dict[tuple[str, str], dict]:
    """
    Run the ``chosen`` runs of ``plan`` through the node graph, one after the other.

    The ``chosen`` runs of ``plan`` through the node graph, one after the other (each takes the
    2 cores), into ``<experiment>/<controller><suffix>``; ``series`` gets each run's series by
    (name, controller).
    """
    done = {}
    for k, (experiment, controller) in enumerate(chosen, 1):
        started = time.monotonic()
        run_series: dict = {}
        with run_of(k, len(chosen),
                    "graph check") if suffix else run_of(plan.index((experiment, controller)) + 1,
                                                         len(plan)):
            metrics = run_bench(bench_run(experiment, controller, **run_options),
                                out / experiment.name / f"{controller}{suffix}",
                                series_out=run_series)
        if series is not None:
            series[(experiment.name, controller)] = run_series
        done[(experiment.name, controller)] = _result(experiment, controller, metrics,
                                                      time.monotonic() - started,
                                                      "graph", suffix)
    return done


def _timed_in_process(experiment: Experiment, controller: str, run: BenchRun, out_dir: Path,
                      index: int,
                      count: int, suffix: str = "") -> dict:
    """
    Run one in-process run in a pool worker; return its summary entry.

    One in-process run in a pool worker, labelled "run index of count" (an extra run, with a
    ``suffix``, "<suffix> run ..."): its summary entry.
    """
    from .bench_inprocess import run_bench_inprocess

    started = time.monotonic()
    with run_of(index, count, f"{suffix.strip('-')} run" if suffix else "run"):
        metrics = run_bench_inprocess(run, out_dir)
    return _result(experiment, controller, metrics, time.monotonic() - started, "in-process",
                   suffix)


def _result(experiment: Experiment, controller: str, metrics: dict, wall_s: float, path: str,
            suffix: str = "") -> dict:
    """
    Return the foundation's summary entry of a run.

    The foundation's summary entry (name, dir, controller, reference, load_n, metrics) + more;
    ``suffix``: the run folder's (a graph check's).
    """
    return {"name": experiment.name, "dir": f"{experiment.name}/{controller}{suffix}",
            "controller": controller,
            "reference": experiment.spec, "load_n": experiment.load_n,
            "load_profile": experiment.load_profile,
            "path": path, "wall_s": round(wall_s, 1), "metrics": metrics}


def run_demo(out: Path, *, controllers: list[str], experiments: list[Experiment],
             model_file: Path | None,
             rate_factor: float, params_file: Path | None, ambient_c: float | None,
             lockstep_wait_s: float,
             full: bool = False, tentacle: bool = False) -> Path:
    """
    Run the demo: identification, every run, report.md.

    Identification (unless ``model_file``), every run, report.md; ``full``: every run through
    the graph, else every run in process and ``QUICK_GRAPH_RUNS`` through the graph as well (the
    report's graph check). ``tentacle``: chapter 4's cone too (``run_tentacle_demo``;
    summary.json's ``tentacle``).

    One pool of two workers carries the in-process work in the order that keeps both cores busy:
    the FORC experiments, then the runs that need no model (pid's, the tentacle's) while the third
    FORC bag records and the model is fitted here, then gs and ffb and the model's scoring, the
    estimated-input model (``ESTIMATED_INPUT_RUNS``) fitted in one worker meanwhile, and its runs.
    The graph runs come after, alone on the machine.
    """
    from .tentacle_campaign import finish_tentacle_demo, submit_tentacle_demo

    started = time.monotonic()
    identification = None
    plan = plan_runs(experiments, controllers)
    graph = plan if full else [(e, c) for e, c in plan if (e.name, c) in QUICK_GRAPH_RUNS]
    in_process = [] if full else plan
    options = dict(rate_factor=rate_factor, params_file=params_file, ambient_c=ambient_c,
                   lockstep_wait_s=lockstep_wait_s)
    with ProcessPoolExecutor(max_workers=pool_workers()) as pool:
        identifying = None
        if model_file is None and any(c != "pid" for c in controllers):
            progress("identification", 0.0)
            identifying = Identification.start(pool, out, params_file, ambient_c)
        jobs = submit_in_process(pool, out, plan, [(e, c) for e, c in in_process if c == "pid"],
                                 model_file=None, **options)
        tentacle_jobs = submit_tentacle_demo(pool, out) if tentacle and not full else None
        scores = None
        if identifying is not None:
            model_file, scores = identifying.fit(pool)
            progress("identification", 1.0)
        jobs.update(submit_in_process(pool, out, plan,
                                      [(e, c) for e, c in in_process if c != "pid"],
                                      model_file=model_file, **options))
        estimated_jobs = {}
        estimated_model: dict | None = None
        if identifying is not None:
            try:
                estimated_model = identifying.estimated.result()
            except (ThermalModelError, IdentificationError, ModelError) as error:
                # one comparison lost, not the demo: the report says why
                estimated_model = {"error": str(error)}
        if estimated_model is not None and "error" not in estimated_model:
            estimated_jobs = submit_in_process(pool, out, plan, [(e, c) for e, c in plan
                                                                 if (e.name,
                                                                     c) in ESTIMATED_INPUT_RUNS],
                                               suffix=ESTIMATED_SUFFIX,
                                               model_file=out / ESTIMATED_MODEL_FILE,
                                               **options)
        done = {key: job.result() for key, job in jobs.items()}
        identification = scores() if scores is not None else None
        estimated = ({"model": estimated_model,
                      "runs": [job.result() for job in estimated_jobs.values()]}
                     if estimated_model is not None else None)
        tentacle_runs = finish_tentacle_demo(tentacle_jobs) if tentacle_jobs is not None else None
    series: dict = {}
    through_graph = run_through_graph(out, plan, graph, series if full else None,
                                      suffix="" if full else GRAPH_CHECK_SUFFIX,
                                      model_file=model_file, **options)
    if full:
        done.update(through_graph)
    results = [done[(e.name, c)] for e, c in plan]
    checks = [] if full else [{"graph": through_graph[key],
                               "in_process": done[key]} for key in through_graph]
    report = write_report(out, results, identification, experiments, controllers,
                          time.monotonic() - started,
                          series, checks, estimated)
    if tentacle:
        from .tentacle_campaign import run_tentacle_demo

        summary = json.loads((out / "summary.json").read_text())
        summary["tentacle"] = run_tentacle_demo(out, runs=tentacle_runs)
        write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    return report
