"""``slip-stability-monitor``: the analysis of ``slip-bag analyze``, live, on the ROS graph.

It subscribes (raw, like the recorder) to the stride events, the joint states and the stride layer's
reference updates, and to ``/slip/run_config`` (which a replayed bag publishes), and builds the run
exactly as the bag reader does (:class:`slip_sim.bags.reader.RunAccumulator`: the same bytes, decoded by
the same functions). After every stride it runs the bag analysis on what it has
(:func:`slip_sim.bags.report.analyze_run`, with ``live_bootstrap`` resamples and without the model
replay) and publishes the headline numbers on ``/slip/stability`` (one ``slip_biped/stability`` status,
a :class:`~slip_msgs_py.status_wire.StabilityReport`). Every ``summary_every`` strides it logs one line. At
shutdown it runs the full analysis (``bootstrap`` resamples, the model comparison) and writes the report of
``slip-bag analyze --json`` to ``json_out``.

In hardware mode the stride events and joint states on these topics are the state estimator's, as on a
robot. Every model runs (biped, Trunk-SLIP, actuated-SLIP): the first message's joint names set the
layout (:mod:`slip_sim.bags.layouts`). A stride event with another layout, a missing or non-finite
field, or a stride index that does not increase is counted, skipped and reported on ``/diagnostics``
(status ``slip_biped/stability_monitor``); an analysis that fails is reported the same way. The node
never stops on a message.

A stride is analysed once the joint states up to its stamp have arrived (the hip work of its row needs
them); the last ones are analysed at shutdown. The model comparison runs on the model's fast replica,
which a background thread loads as soon as the model is known (the first time after an install it
compiles it, ~30 s for the biped), so the report at shutdown does not wait for it.
"""

from __future__ import annotations

import math
import sys
import threading
import time
from collections import Counter
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.subscription import Subscription
from std_msgs.msg import String

from slip_msgs_py import topics
from slip_msgs_py.status_wire import STABILITY_KEYS, StabilityReport, make_status
from slip_sim.bags.errors import BagError
from slip_sim.bags.reader import RunAccumulator, stored_model
from slip_sim.bags.writer import decode_run_config, leading_stamp
from slip_sim.config import ConfigError, resolve_config_path
from slip_sim.nodes.recorder import RECORD_QOS, get_message
from slip_sim.shared.node_main import run_node, spin_then_drain, take_all

NODE_NAME = "slip_stability_monitor"
DIAGNOSTIC_NAME = "slip_biped/stability_monitor"
REQUIRED_FIELDS = ("stride_index", "stride_time", "stride_length", "mean_speed", "hip_work")


class StabilityMonitorNode(Node):
    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        describe = ParameterDescriptor
        self.declare_parameter("config", "", describe(description="model YAML (cost of transport, model "
                               "comparison); default: /slip/run_config of a replayed bag"))
        self.declare_parameter("json_out", "", describe(description="write the final report (slip-bag analyze "
                               "--json) here at shutdown"))
        self.declare_parameter("bootstrap", 400, describe(description="resamples of the final report"))
        self.declare_parameter("live_bootstrap", 0, describe(description="resamples after each stride (0: the "
                               "first-order interval alone)"))
        self.declare_parameter("summary_every", 10, describe(description="log a summary every N strides (0: never)"))
        self.json_out = str(self.get_parameter("json_out").value)
        self.bootstrap = int(self.get_parameter("bootstrap").value)
        self.live_bootstrap = int(self.get_parameter("live_bootstrap").value)
        self.summary_every = int(self.get_parameter("summary_every").value)
        if min(self.bootstrap, self.live_bootstrap, self.summary_every) < 0:
            raise ConfigError("bootstrap, live_bootstrap and summary_every must be >= 0")
        self.model: tuple[Any, Any] | None = None
        config = str(self.get_parameter("config").value)
        if config:
            text = _read(config)
            self.model = stored_model({"slip_biped.config": text})
            if self.model is None:
                raise ConfigError(f"config {config}: not a configuration that loads")
            _load_replica(self.model)
        self.run = RunAccumulator(skip_bad_states=True)
        self.skipped: Counter[str] = Counter()
        self.taken = 0
        self.last_index: int | None = None
        self.last_state_stamp = -1
        self.waiting: list[tuple[int, int]] = []  # (stamp ns, strides up to it) of strides not yet analysed
        self.logged = 0  # summaries logged (one per summary_every strides analysed)
        self.latest: dict[str, str] = {}
        self.pub_status = self.create_publisher(DiagnosticArray, topics.STABILITY.name, topics.RELIABLE)
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS.name, topics.RELIABLE)
        self.raw: dict[str, Subscription] = {}
        for topic in (topics.STRIDE, topics.JOINT_STATES, topics.STRIDE_LAYER_REFERENCES):
            self.raw[topic.name] = self.create_subscription(
                get_message(topic.type_name), topic.name, self._receiver(topic.name), RECORD_QOS, raw=True)
        self.create_subscription(String, topics.RUN_CONFIG.name, self._on_run_config, RECORD_QOS, raw=True)

    # ---------------------------------------------------------------- messages
    def _receiver(self, topic: str) -> Callable[[bytes], None]:
        def receive(data: bytes) -> None:
            self._handle(topic, data)
            take_all(self.raw, self._handle)  # one wakeup empties every queue (thousands a second at --rate 10)
            self._analyse_ready()

        return receive

    def _handle(self, topic: str, raw: bytes) -> None:
        self.taken += 1
        try:
            if topic == topics.JOINT_STATES.name:
                self.run.add_state(raw)
                stamp = leading_stamp(raw)
                if stamp is not None:
                    self.last_state_stamp = max(self.last_state_stamp, stamp)
                return
            msg = self.run.deserialize(raw, topics.STRIDE.type_name)
            if topic == topics.STRIDE.name:
                reason = self._stride_problem(msg)
                if reason:
                    self._skip(reason)
                    return
                self.last_index = int(msg.position[list(msg.name).index("stride_index")])
                self.waiting.append((int(msg.header.stamp.sec) * 10**9 + int(msg.header.stamp.nanosec),
                                     len(self.run.strides) + 1))
            self.run.add_decoded(topic, msg)
        except Exception as exc:  # a message that does not decode: skipped, never fatal
            self._skip(f"{topic}: undecodable ({type(exc).__name__}: {str(exc)[:60]})")

    def _stride_problem(self, msg: Any) -> str:
        """Why a stride event cannot be used ('' if it can)."""
        from slip_msgs_py.biped_wire import WireError
        from slip_sim.bags.layouts import layout_of

        try:
            layout = self.run.layout or layout_of(msg.name, topics.STRIDE.name)
            layout.check([msg], topics.STRIDE.name)
        except (WireError, BagError) as exc:
            return str(exc)
        fields = layout.fields(msg)
        missing = [name for name in REQUIRED_FIELDS if name not in fields]
        if missing:
            return f"stride event: {missing[0]!r} is missing"
        if not all(math.isfinite(v) for v in fields.values()):
            return "stride event: a field is not finite"
        index = int(fields["stride_index"])
        if self.last_index is not None and index <= self.last_index:
            return f"stride event: stride_index {index} after {self.last_index} (not increasing)"
        return ""

    def _on_run_config(self, data: bytes) -> None:
        if self.model is not None or str(self.get_parameter("config").value):
            return
        try:
            self.model = stored_model(decode_run_config(data))
            if self.model is not None:
                _load_replica(self.model)
        except Exception as exc:  # a configuration that does not build: analysed without a model
            self._diagnostic(DiagnosticStatus.WARN, f"/slip/run_config unusable: {type(exc).__name__}: "
                             f"{str(exc)[:100]}")

    def _skip(self, reason: str) -> None:
        self.skipped[reason] += 1
        self._diagnostic(DiagnosticStatus.WARN, f"skipped a message ({self.skipped[reason]}x): {reason}",
                         skipped_messages=sum(self.skipped.values()))

    def _diagnostic(self, level: bytes, message: str, **values: object) -> None:
        status = make_status(DIAGNOSTIC_NAME, message, self.get_name(), values, level=level)
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        array.status = [status]
        self.pub_diag.publish(array)

    # ---------------------------------------------------------------- analysis
    def _analyse_ready(self, final: bool = False) -> None:
        """Publish the analysis once for the strides whose joint states have all arrived."""
        ready = [w for w in self.waiting if final or w[0] <= self.last_state_stamp]
        if not ready:
            return
        self.waiting = [w for w in self.waiting if w not in ready]
        self.analyse(ready[-1][1])

    def analyse(self, count: int) -> None:
        """Analyse the first ``count`` strides (those whose joint states have arrived) and publish."""
        try:
            self._analyse(count)
        except Exception as exc:  # reported, never fatal
            self._diagnostic(DiagnosticStatus.ERROR, f"analysis failed: {type(exc).__name__}: {str(exc)[:100]}")

    def _analyse(self, count: int) -> None:
        from slip_sim.bags.report import analyze_run

        rejected = len(self.run.rejected)
        run = self.run.run()
        for reason in self.run.rejected[rejected:]:  # joint states the accumulator dropped
            self._skip(reason)
        run.strides = run.strides[:count]
        if not run.strides or len(run.states) < 2:
            return
        result = analyze_run(run, self.model, None, self.live_bootstrap, compare=False)
        self.latest = status_values(result.report, sum(self.skipped.values()))
        rm = result.report.get("return_map")
        status = StabilityReport(self.latest, headline(self.latest), self.get_name(),
                                 rm is None or bool(rm["identifiable"])).to_status()
        array = DiagnosticArray()
        stamp = run.strides[-1].header.stamp
        array.header.stamp = Time(sec=int(stamp.sec), nanosec=int(stamp.nanosec))  # the stride's sim time
        array.status = [status]
        self.pub_status.publish(array)
        if self.summary_every and len(run.strides) // self.summary_every > self.logged:
            self.logged = len(run.strides) // self.summary_every
            self.get_logger().info(f"stride {self.latest['stride_index']}: {status.message}")

    def finish(self) -> None:
        """At shutdown: the strides still waiting, then the full report to ``json_out``."""
        self._analyse_ready(final=True)
        if not self.json_out:
            return
        from slip_sim.bags.report import analyze_run, report_json

        try:
            run = self.run.run()
        except Exception as exc:
            self.get_logger().error(f"{self.json_out} not written: {type(exc).__name__}: {str(exc)[:100]}")
            return
        if not run.strides or len(run.states) < 2:
            self.get_logger().warning(f"no complete stride received; {self.json_out} not written")
            return
        started = time.monotonic()
        try:
            report = analyze_run(run, self.model, None, self.bootstrap).report
            Path(self.json_out).parent.mkdir(parents=True, exist_ok=True)
            Path(self.json_out).write_text(report_json(report) + "\n")
        except Exception as exc:  # a user's path, or an analysis that fails: one line, never a traceback
            self.get_logger().error(f"{self.json_out} not written: {type(exc).__name__}: {str(exc)[:100]}")
            return
        seconds = time.monotonic() - started
        self.get_logger().info(f"wrote {self.json_out} ({len(run.strides)} strides, {seconds:.1f} s)")


def _load_replica(model: tuple[Any, Any]) -> None:
    """Load the model's fast replica (numba's cache, or a compilation) in a daemon thread: one stride from
    the configuration's guess. The final report's engine then finds it ready (numba's compiler lock
    makes it wait for a compilation still under way); a failure here is the report's to say."""
    from slip_sim.analysis.engines import exact_engine
    from slip_sim.closed_loop import registry

    config, sim = model

    def stride() -> None:
        try:
            exact_engine(sim).stride(registry.to_internal(sim, config.guess))
        except Exception:  # the final report runs the same engine and reports what fails
            pass

    threading.Thread(target=stride, name="slip_replica_load", daemon=True).start()


def _read(path: str) -> str:
    try:
        return resolve_config_path(path).read_text()
    except OSError as exc:
        raise ConfigError(f"config {path}: {exc.strerror}") from None


def _text(value: object, digits: int = 6) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return ""
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return str(value)


def status_values(report: dict[str, Any], skipped: int) -> dict[str, str]:
    """The :data:`~slip_msgs_py.status_wire.STABILITY_KEYS` values of a report (``slip-bag analyze``'s)."""
    rows = report["strides"]
    last = rows[-1]
    steady = report.get("steady_state", {})
    rm = report.get("return_map", {})
    interval = rm.get("max_abs_eigenvalue_interval", [None, None])
    recoveries = report.get("recoveries", [])
    values = {
        "stride_index": last["index"], "strides": len(rows), "time_s": last["time"],
        "speed_mps": next(iter(last["section"].values())), "mean_speed_mps": last["mean_speed"],
        "cost_of_transport": last["cost_of_transport"], "steady_first_stride": steady.get("first_stride"),
        "steady_last_stride": steady.get("last_stride"),
        "steady_speed_mps": steady.get("mean", {}).get("speed"),
        "max_abs_eigenvalue": rm.get("max_abs_eigenvalue"), "max_abs_eigenvalue_low": interval[0],
        "max_abs_eigenvalue_high": interval[1], "eigenvalue_condition": rm.get("eigenvalue_condition"),
        "identifiable": "" if not rm else str(rm["identifiable"]).lower(), "pairs": rm.get("pairs"),
        "perturbations": len(recoveries),
        "last_recovery_strides": recoveries[-1]["recovery_strides"] if recoveries else None,
        "skipped_messages": skipped,
    }
    return {k: _text(values[k]) for k in STABILITY_KEYS}


def headline(values: dict[str, str]) -> str:
    """One line: speed, cost of transport, steady state, max|eig| with its interval, recoveries."""
    parts = [f"{values['strides']} strides, v {values['speed_mps'][:6]} m/s, CoT {values['cost_of_transport'][:6]}"]
    if values["steady_first_stride"]:
        parts.append(f"steady {values['steady_first_stride']}..{values['steady_last_stride']}")
    if values["max_abs_eigenvalue"]:
        verdict = "" if values["identifiable"] == "true" else " (not identifiable)"
        low, high = float(values["max_abs_eigenvalue_low"] or "nan"), float(values["max_abs_eigenvalue_high"] or "nan")
        parts.append(f"max|eig| {float(values['max_abs_eigenvalue']):.4f} ({low:.3f}..{high:.3f}){verdict}")
    if values["perturbations"] != "0":
        parts.append(f"{values['perturbations']} perturbations, last recovered in "
                     f"{values['last_recovery_strides'] or '-'} strides")
    return "; ".join(parts)


def monitor(node: StabilityMonitorNode) -> None:
    spin_then_drain(node, lambda: node.taken)


def main(argv: Sequence[str] | None = None) -> int:
    return run_node("slip-stability-monitor", StabilityMonitorNode, monitor, (ConfigError, BagError, OSError), argv,
                    StabilityMonitorNode.finish, own_signals=True)


if __name__ == "__main__":
    sys.exit(main())
