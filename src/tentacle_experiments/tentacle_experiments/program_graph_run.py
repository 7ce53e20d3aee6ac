"""
An identification program through the node graph, on the mock driver or a real bench.

The graph of ``tentacle_bringup.identification_graph``: the driver (mock_driver, faster than
real time in lockstep; or serial_driver in real time, on a Teensy's port or over a virtual
device on a pty), program_player and the recorder, as processes over DDS. This runner is the
RunProgram action's client, as ``ros2 action send_goal`` would be: it sends the goal, shows
its feedback as a progress bar with the time left, and on Ctrl-C cancels it (the player
commands 0 at once, the driver's watchdog backs it), then stops the graph so that the bag
closes readable, marked unfinished. The bag is the one ``run_experiment`` writes in process:
the same topics, the same /experiment/info fields, so ``identify`` takes either.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from rclpy.action import ActionClient
from tentacle_msgs.action import RunProgram

from tentacle_bag import run_finished
from tentacle_bringup import (IDENTIFICATION_CONFIG, Graph, GraphError, NodeSpec, by_role,
                              free_domain_id, identification_graph, share_config)
from tentacle_control.identification_schedules import FORC_CURVES, program_holds, program_slice
from tentacle_control.program_player import ACTION_NAME, PLAYING_MESSAGE
from tentacle_driver.publishers import STREAMING_MESSAGE
from tentacle_model.bench import SATURATION_DUTY

from .bench_graph_run import driver_spec
from .graph_runs import REAL_TIME_START_BUDGET_S, loop_niceness, wait_for_log
from .progress import progress
from .sim_clock import RunnerNode

CANCEL_BUDGET_S = 10.0  # wall time for a cancelled goal's result before the graph is stopped


@dataclass(frozen=True)
class ProgramRun:
    """
    One identification program through the graph.

    ``driver``: mock (the virtual plant inside mock_driver, at ``rate_factor``) or serial (real
    time; ``port``: the Teensy, else a virtual device on a pty with the same plant). ``load_n``,
    ``ambient_c``, ``plant_params``: the virtual plant's (on a real bench the load is what hangs
    there; ``load_n`` is recorded for identification).
    """

    program: str
    load_n: float = 2.5
    saturation_duty: float = SATURATION_DUTY
    hold_scale: float = 1.0
    curves: int = FORC_CURVES
    driver: str = "mock"
    port: str | None = None
    rate_factor: float = 30.0
    ambient_c: float | None = None
    plant_params: Path | None = None
    overheat_c: float = 80.0
    lockstep_wait_s: float = 0.05
    load_profile: str | None = None  # serial_driver_spec's: a program holds its load
    self_sensing: bool = False  # the driver's: /bench/resistance recorded too
    # a resumed campaign (campaign_pieces.resume_of): where this piece starts, and whose it is
    start_s: float = 0.0
    campaign: str = ""

    @property
    def name(self) -> str:
        return self.program

    def duration_s(self) -> float:
        """Return this piece's length in bench time: the program's from ``start_s``."""
        holds = program_holds(self.program, self.saturation_duty, self.hold_scale,
                              curves=self.curves)
        return sum(hold.seconds for hold in program_slice(holds, self.start_s))


@dataclass
class ProgramResult:
    bag: Path
    finished: bool
    message: str
    played_s: float


class ProgramClient(RunnerNode):
    """The RunProgram action's client, in this process (a runner node of its own)."""

    def __init__(self, domain_id: int, check: Callable[[], None]):
        """``check()`` runs between spins: it raises if the graph's processes have failed."""
        super().__init__(domain_id, "program_runner")
        self.check = check
        self._client = ActionClient(self._node, RunProgram, ACTION_NAME)
        self.feedback: RunProgram.Feedback | None = None

    def spin(self, seconds: float) -> None:
        self._executor.spin_once(timeout_sec=seconds)
        self.check()

    def send(self, run: ProgramRun, budget_s: float):
        """Send ``run``'s goal once the server is up; return its accepted goal handle."""
        end = time.monotonic() + budget_s
        while not self._client.server_is_ready():
            if time.monotonic() > end:
                raise GraphError(f"{run.program}: no {ACTION_NAME} action server within "
                                 f"{budget_s:.0f} s (is program_player running?)")
            self.spin(0.1)
        goal = RunProgram.Goal(program=run.program, load_n=float(run.load_n),
                               saturation_duty=float(run.saturation_duty),
                               hold_scale=float(run.hold_scale), curves=int(run.curves),
                               start_s=float(run.start_s), campaign=run.campaign)
        sent = self._client.send_goal_async(goal, feedback_callback=self._on_feedback)
        handle = self._wait(sent, end, run)
        if not handle.accepted:
            raise GraphError(f"{run.program}: program_player refused the goal (its log says why)")
        return handle

    def _on_feedback(self, message) -> None:
        self.feedback = message.feedback

    def _wait(self, future, end: float, run: ProgramRun):
        while not future.done():
            if time.monotonic() > end:
                raise GraphError(f"{run.program}: program_player did not answer in time")
            self.spin(0.1)
        return future.result()

    def result(self, handle, budget_s: float, run: ProgramRun) -> RunProgram.Result:
        """Wait for the goal's result, at most ``budget_s``, showing its feedback."""
        future = handle.get_result_async()
        end = time.monotonic() + budget_s
        while not future.done():
            if time.monotonic() > end:
                raise GraphError(f"{run.program}: no result within {budget_s:.0f} s of wall time")
            self.spin(0.2)
            if self.feedback is not None:
                progress(run.program, self.feedback.progress)
        return future.result().result

    def cancel(self, handle, run: ProgramRun) -> RunProgram.Result | None:
        """Cancel the goal and return its result, or None if none came within the budget."""
        handle.cancel_goal_async()
        try:
            return self.result(handle, CANCEL_BUDGET_S, run)
        except GraphError:
            return None


def run_program_graph(run: ProgramRun, out: Path, *,
                      domain_id: int | None = None) -> ProgramResult:
    """
    Play ``run`` through the identification graph into the bag directory ``out``.

    ``out`` must not exist; the processes' logs go to ``<out>.logs``. Ctrl-C (KeyboardInterrupt)
    cancels the program, stops the graph and re-raises once the bag is closed.
    """
    if run.driver not in ("mock", "serial"):
        raise GraphError(f"{run.program}: driver '{run.driver}' is not mock or serial")
    real_time = run.rate_factor == 1.0
    if run.driver == "serial" and not real_time:
        raise GraphError(f"{run.program}: the serial driver runs in real time (rate factor 1, "
                         f"not {run.rate_factor:g})")
    if run.port is not None and run.driver != "serial":
        raise GraphError(f"{run.program}: a port ({run.port}) is for the serial driver")
    if out.exists():
        raise GraphError(f"{out}: already exists; a bag is never overwritten")
    duration = run.duration_s()
    nodes = by_role(identification_graph(driver=f"{run.driver}_driver"))
    params_file = share_config(IDENTIFICATION_CONFIG)
    logs = out.with_name(out.name + ".logs")
    domain_id = free_domain_id() if domain_id is None else domain_id
    graph = Graph(logs, domain_id)
    sim = {} if real_time else {"use_sim_time": True}
    driver_params = {"rate_factor": run.rate_factor, "load_n": run.load_n, "start_delay_s": 1.0,
                     "wait_for_subscribers": 1, "overheat_c": run.overheat_c,
                     "command_timeout_s": min(60.0, 0.5 * max(1.0, run.rate_factor / 5.0)),
                     "lockstep_wait_s": run.lockstep_wait_s}
    if run.ambient_c is not None:
        driver_params["ambient_c"] = run.ambient_c
    if run.plant_params is not None:
        driver_params["params_file"] = str(run.plant_params)
    if run.self_sensing:
        driver_params["self_sensing"] = True
    device = None
    client: ProgramClient | None = None
    handle = None
    result: RunProgram.Result | None = None
    try:
        device, driver = driver_spec(run, logs, driver_params, nodes["driver"], params_file)
        graph.start(NodeSpec.of(nodes["recorder"], params_file, {**sim, "output": str(out)}))
        graph.start(NodeSpec.of(nodes["player"], params_file, sim,
                                niceness=loop_niceness(real_time)[1]))
        client = ProgramClient(domain_id, graph.check)
        if real_time:  # on a device the samples flow first; the program starts at one of them
            graph.start(driver)
            wait_for_log(graph, driver.name, STREAMING_MESSAGE, REAL_TIME_START_BUDGET_S,
                         run.program)
            handle = client.send(run, REAL_TIME_START_BUDGET_S)
        else:  # the goal waits for the first sample, which waits for the player and recorder
            handle = client.send(run, REAL_TIME_START_BUDGET_S)
            driver.parameters["wait_for_clock_subscribers"] = graph.sim_time_nodes()
            graph.start(driver)
        wait_for_log(graph, nodes["player"].name, PLAYING_MESSAGE, REAL_TIME_START_BUDGET_S,
                     run.program)
        result = client.result(handle, REAL_TIME_START_BUDGET_S + 5.0 * duration / run.rate_factor,
                               run)
        progress(run.program, 1.0)
    except KeyboardInterrupt:
        if client is not None and handle is not None:
            result = client.cancel(handle, run)
        raise
    finally:
        if client is not None:
            client.close()
        killed = graph.stop()
        if device is not None:
            device.stop()
        if killed:
            raise GraphError(f"{run.program}: node(s) {', '.join(killed)} did not stop on SIGINT")
    finished = bool(result.finished) and run_finished(out) is True
    return ProgramResult(out, finished, result.message, result.played_s)
