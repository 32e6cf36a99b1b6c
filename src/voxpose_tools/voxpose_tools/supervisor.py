"""Bring-up without ros2 launch: each node of the graph in its own process.

N segmentation nodes (one per camera of the rig, in the camera's namespace), the carving node and
the tracker node, all with one parameters YAML, the rig file and the project's DDS defaults.
``supervisor --rig RIG.yaml [--params P.yaml]`` runs them until Ctrl-C, reporting a node that
dies; ``Graph`` is the same as a library for ``voxpose process`` and the tests.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from voxpose_common.dds import ros_env
from voxpose_common.rig import Rig, RigError, load_rig
from voxpose_tools.graph import graph_nodes, ros_args

# Bounded waits when the graph is taken down: after SIGINT, after SIGTERM, after SIGKILL (s).
STOP_SIGINT_S, STOP_SIGTERM_S, STOP_SIGKILL_S = 10.0, 5.0, 5.0


class Stop(Exception):
    """A signal asked the supervisor (or `process`) to take the graph down."""


def raise_on_signals(signals=(signal.SIGINT, signal.SIGTERM, signal.SIGHUP)) -> None:
    """From now on SIGINT, SIGTERM and SIGHUP raise Stop wherever the main thread is (start-up,
    waiting, running), so that the caller's `finally` takes every child down."""
    def handler(signum, _frame):
        raise Stop(signal.Signals(signum).name)

    for sig in signals:
        signal.signal(sig, handler)


def ignore_signals(signals=(signal.SIGINT, signal.SIGTERM, signal.SIGHUP)) -> dict:
    """While the graph is being taken down, a second Ctrl-C must not interrupt that; returns the
    handlers it replaced (for restore_signals)."""
    old = {}
    for sig in signals:
        with contextlib.suppress(ValueError):  # not the main thread: signals are not ours to handle
            old[sig] = signal.signal(sig, signal.SIG_IGN)
    return old


def restore_signals(old: dict) -> None:
    for sig, handler in old.items():
        signal.signal(sig, handler)


def executable(pkg: str, exe: str) -> str:
    """lib/PKG/EXE under the package prefix from the ament index (what `ros2 run` executes)."""
    from ament_index_python.packages import get_package_prefix

    return str(Path(get_package_prefix(pkg)) / "lib" / pkg / exe)


def qualified_node_names(node) -> set[str]:
    """Fully qualified names (/ns/name) of the nodes an rclpy node sees in the graph."""
    return {(ns.rstrip("/") + "/" + n) for n, ns in node.get_node_names_and_namespaces()}


@dataclass
class NodeSpec:
    name: str  # fully qualified node name, e.g. /cam0/segmentation
    cmd: list[str]
    env: dict[str, str] = field(default_factory=dict)  # over the graph's environment (a host's peers)


@dataclass
class Graph:
    """The processes of one voxpose graph."""

    rig_path: Path
    params_path: Path | None = None
    log_dir: Path = Path("log")
    domain_id: int | None = None
    segmentation: bool = True
    lossless: bool = False  # every stage reliable KEEP_ALL in and out (offline processing)
    image_transport: str = "raw"  # or "compressed": segmentation reads <image_topic>/compressed
    silhouette_transport: str = "raw"  # or "compressed": carving reads <silhouette_topic>/compressed (PNG)
    extra: list[NodeSpec] = field(default_factory=list)
    procs: dict[str, subprocess.Popen] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.rig: Rig = load_rig(self.rig_path)

    def _ros_args(self, *more: str) -> list[str]:
        args = ["--ros-args", *more]
        if self.params_path is not None:
            args += ["--params-file", str(self.params_path)]
        if self.lossless:
            args += ["-p", "lossless:=true"]
        return args

    def specs(self) -> list[NodeSpec]:
        """The graph's nodes (voxpose_tools.graph, as the launch file starts them) as processes."""
        nodes = graph_nodes(self.rig, self.rig_path, self.segmentation, self.image_transport,
                            self.silhouette_transport)
        return [NodeSpec(n.fqn, [executable(n.package, n.executable), *self._ros_args(*ros_args(n))])
                for n in nodes] + list(self.extra)

    def start(self, specs: list[NodeSpec] | None = None) -> None:
        self.log_dir.mkdir(parents=True, exist_ok=True)
        env = ros_env(self.domain_id)
        stops = {signal.SIGINT, signal.SIGTERM, signal.SIGHUP}
        for spec in specs if specs is not None else self.specs():
            log = open(self.log_dir / (spec.name.strip("/").replace("/", "_") + ".log"), "ab")  # noqa: SIM115
            # a stop signal arriving now waits until the child is in procs (else nothing would stop
            # it); the child itself starts with the signals unblocked
            signal.pthread_sigmask(signal.SIG_BLOCK, stops)
            try:
                self.procs[spec.name] = subprocess.Popen(
                    spec.cmd, env={**env, **spec.env}, stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
                    preexec_fn=lambda: signal.pthread_sigmask(signal.SIG_UNBLOCK, stops))  # noqa: PLW1509
            finally:
                signal.pthread_sigmask(signal.SIG_UNBLOCK, stops)
                log.close()

    def cpu_seconds(self, names: list[str] | None = None) -> float:
        """CPU time (user + system, s) the named nodes' processes (default: the graph's stages, not
        the extra nodes) have used so far; from /proc (0 where it cannot be read)."""
        names = names if names is not None else [s.name for s in self.specs() if s not in self.extra]
        by_node = self.cpu_by_node()
        return sum(by_node.get(n, 0.0) for n in names)

    def cpu_by_node(self) -> dict[str, float]:
        """CPU time (user + system, s, every thread) of each running node's process, from /proc."""
        tick = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
        out = {}
        for name, p in self.procs.items():
            if p.poll() is not None:
                continue
            try:
                fields = Path(f"/proc/{p.pid}/stat").read_text().rsplit(")", 1)[1].split()
                out[name] = (int(fields[11]) + int(fields[12])) / tick  # utime, stime
            except (OSError, IndexError, ValueError):
                continue
        return out

    def dead(self) -> dict[str, int]:
        """Nodes that have exited, with their exit codes."""
        return {n: p.returncode for n, p in self.procs.items() if p.poll() is not None}

    def stop_node(self, name: str, timeout: float = STOP_SIGINT_S, interrupted: bool = False) -> int:
        """SIGINT (unless `interrupted`: sent already), then SIGTERM, then SIGKILL (to the node's
        whole process group), each after a bounded wait; the exit code."""
        p = self.procs[name]
        for sig, wait in ((signal.SIGINT, timeout), (signal.SIGTERM, STOP_SIGTERM_S), (signal.SIGKILL, STOP_SIGKILL_S)):
            if p.poll() is not None:
                break
            if sig == signal.SIGKILL:  # where it hangs, into its log (run_node's SIGUSR1 handler)
                with contextlib.suppress(ProcessLookupError):
                    os.kill(p.pid, signal.SIGUSR1)
                    time.sleep(0.5)
            if not (sig == signal.SIGINT and interrupted):  # (a second SIGINT lands in the node's cleanup)
                try:
                    os.killpg(p.pid, sig) if sig != signal.SIGINT else p.send_signal(sig)
                except ProcessLookupError:
                    break
            try:
                p.wait(wait)
            except subprocess.TimeoutExpired:
                print(f"supervisor: {name} did not stop within {wait:.0f} s of {signal.Signals(sig).name}",
                      file=sys.stderr, flush=True)
        return p.returncode if p.returncode is not None else -signal.SIGKILL

    def stop(self, timeout: float = STOP_SIGINT_S) -> dict[str, int]:
        """SIGINT every node (as Ctrl-C), wait, then escalate for those that hang; exit codes by node."""
        for p in self.procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        return {n: self.stop_node(n, timeout, interrupted=True) for n in list(self.procs)}


class GraphWatcher:
    """An rclpy node of the supervisor's own, to see which nodes and subscriptions exist."""

    def __init__(self, domain_id: int | None) -> None:
        import rclpy

        self._rclpy = rclpy
        self.ctx = rclpy.Context()
        dom = domain_id if domain_id is not None else int(os.environ.get("ROS_DOMAIN_ID", "0"))
        rclpy.init(context=self.ctx, domain_id=dom)
        self.node = rclpy.create_node("voxpose_supervisor_watch", context=self.ctx)
        from rclpy.executors import SingleThreadedExecutor

        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)

    def node_names(self) -> set[str]:
        return qualified_node_names(self.node)

    def wait(self, missing_fn, timeout: float, graph: Graph | None = None) -> list[str]:
        """Poll missing_fn() until it returns [] (or a node of graph died); returns what is missing."""
        end = time.monotonic() + timeout
        missing = missing_fn()
        while missing and time.monotonic() < end and not (graph is not None and graph.dead()):
            time.sleep(0.1)
            missing = missing_fn()
        return missing

    def wait_for_nodes(self, names: list[str], timeout: float, graph: Graph | None = None) -> list[str]:
        return self.wait(lambda: [n for n in names if n not in self.node_names()], timeout, graph)

    def wait_for_subscribers(self, topics: list[str] | dict[str, int], timeout: float,
                             graph: Graph | None = None) -> list[str]:
        """Wait until every topic has a subscriber (or, for a dict, the given number of them)."""
        need = topics if isinstance(topics, dict) else dict.fromkeys(topics, 1)
        return self.wait(lambda: [t for t, n in need.items() if self.node.count_subscribers(t) < n], timeout, graph)

    def count_messages(self, topic: str, msg_type, stamps: list[int] | None = None) -> list[float]:
        """Start counting messages on topic (reliable, depth 100); returns the list of arrival times
        (and appends each message's header stamp, ns, to `stamps` if given)."""
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        arrivals: list[float] = []

        def arrived(msg) -> None:
            if stamps is not None:
                stamps.append(int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec))
            arrivals.append(time.monotonic())

        self.node.create_subscription(msg_type, topic, arrived,
                                      QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
        return arrivals

    def latest(self, topic: str, msg_type, convert) -> list:
        """Keep convert(newest message on topic) in the returned one-element list, for messages
        that convert does not map to None (reliable, depth 10)."""
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        latest: list = [None]

        def keep(msg) -> None:
            value = convert(msg)
            if value is not None:
                latest[0] = value

        self.node.create_subscription(msg_type, topic, keep, QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        return latest

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=max(0.0, min(0.05, end - time.monotonic())))

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self._rclpy.shutdown(context=self.ctx)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="supervisor", description=__doc__.splitlines()[0])
    ap.add_argument("--rig", required=True, help="rig calibration file")
    ap.add_argument("--params", help="parameters YAML for every node")
    ap.add_argument("--log-dir", default="log/voxpose", help="one log file per node")
    ap.add_argument("--no-segmentation", action="store_true", help="silhouettes come from elsewhere")
    args = ap.parse_args(argv)
    try:
        graph = Graph(Path(args.rig), Path(args.params) if args.params else None, Path(args.log_dir),
                      segmentation=not args.no_segmentation)
    except RigError as exc:
        print(f"supervisor: {exc}", file=sys.stderr)
        return 2
    raise_on_signals()
    reason = "stopped"
    try:
        graph.start()
        watcher = GraphWatcher(None)
        try:
            missing = watcher.wait_for_nodes([s.name for s in graph.specs()], 30.0, graph)
        finally:
            watcher.close()
        print(f"supervisor: graph up ({len(graph.procs)} nodes)" + (f", missing {missing}" if missing else ""),
              flush=True)
        reported: set[str] = set()
        while True:
            for name, rc in graph.dead().items():
                if name not in reported:
                    print(f"supervisor: node {name} died with exit code {rc} (log: {args.log_dir})", flush=True)
                    reported.add(name)
            time.sleep(0.5)
    except (Stop, KeyboardInterrupt) as exc:
        reason = f"stopped by {exc or 'SIGINT'}"
    finally:
        ignore_signals()
        codes = graph.stop()
    bad = {n: c for n, c in codes.items() if c not in (0, -signal.SIGINT)}
    print(f"supervisor: {reason}; exit codes {codes}", flush=True)
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
