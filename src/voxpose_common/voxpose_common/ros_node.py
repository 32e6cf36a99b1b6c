"""Helpers shared by the nodes: declared parameters with descriptors, counters, clean main()."""

from __future__ import annotations

import dataclasses
import faulthandler
import math
import signal
import sys
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from voxpose_common.dds import apply_defaults
from voxpose_common.node_runtime import StopWatch, limit_threads, make_executor
from voxpose_common.params import ParamInfo, check_value, param_fields
from voxpose_common.text import counted


def _descriptor(description: str, read_only: bool, dynamic_typing: bool, default: Any,
                minimum: float | None, maximum: float | None) -> ParameterDescriptor:
    desc = ParameterDescriptor(description=description, read_only=read_only, dynamic_typing=dynamic_typing)
    if (minimum is not None or maximum is not None) and isinstance(default, int | float) \
            and not isinstance(default, bool):
        if isinstance(default, float):
            desc.floating_point_range = [FloatingPointRange(
                from_value=float(-math.inf if minimum is None else minimum),
                to_value=float(math.inf if maximum is None else maximum), step=0.0)]
        else:
            desc.integer_range = [IntegerRange(from_value=int(-(2**63) if minimum is None else minimum),
                                               to_value=int(2**63 - 1 if maximum is None else maximum), step=1)]
    return desc


def declare(node: Node, name: str, default: Any, description: str, read_only: bool = True,
            dynamic_typing: bool = False, minimum: float | None = None, maximum: float | None = None,
            choices: tuple = ()) -> Any:
    """Declare a parameter with a descriptor (and its range) and return its value. Parameters are
    read-only (set at start-up, a later `ros2 param set` is refused) unless a LiveParameters
    applies them. dynamic_typing: any type is accepted (`-p source:=0` is an integer on the
    command line). A value from the command line or a params file that is out of range, not one
    of the choices or of the wrong type is refused with an error line and the default declared:
    bad input never stops the node, and the parameter says what the node uses."""
    desc = _descriptor(description, read_only, dynamic_typing, default, minimum, maximum)
    # rclpy keeps the command line's and the params files' values here until they are declared
    override = getattr(node, "_parameter_overrides", {}).get(name)
    why = check_value(ParamInfo(description, minimum, maximum, choices=tuple(choices)), override.value) \
        if override is not None else None
    if why is None:
        try:
            return node.declare_parameter(name, default, desc).value
        except (InvalidParameterValueException, InvalidParameterTypeException) as exc:
            why = str(exc)
    node.get_logger().error(f"parameter {name} {why}: using the default {default!r}")
    return node.declare_parameter(name, default, desc, ignore_override=True).value


def _setter(obj: Any, name: str) -> Callable[[Any], None]:
    def set_field(value: Any) -> None:
        setattr(obj, name, value)

    return set_field


def declare_params(node: Node, cls: type, prefix: str = "", live: LiveParameters | None = None,
                   defaults: Any = None) -> Any:
    """Declare every parameter field of a core's parameter dataclass (voxpose_common.params) as
    prefix.field (or field), with its description, range, choices and read-only flag; return the
    filled instance. Live fields (with `live`) are applied to that instance when set, which the
    core reads every frame. `defaults`: an instance whose values are the defaults (a preset)."""
    obj = cls() if defaults is None else dataclasses.replace(defaults)
    for field_name, info in param_fields(cls):
        name = f"{prefix}.{field_name}" if prefix else field_name
        default = getattr(obj, field_name)
        if live is not None and info.live:
            value = live.declare(name, default, info.description, _setter(obj, field_name),
                                 minimum=info.minimum, maximum=info.maximum, choices=info.choices)
        else:
            value = declare(node, name, default, info.description, dynamic_typing=info.dynamic_typing,
                            minimum=info.minimum, maximum=info.maximum, choices=info.choices)
        if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        setattr(obj, field_name, value)
    return obj


class LiveParameters:
    """Parameters a node applies while it runs (`ros2 param set`): each is validated (its type, its
    range or choices, finite) and handed to its setter; a change that fails is refused with the
    reason and nothing is applied. Call activate() after the node's declarations."""

    def __init__(self, node: Node) -> None:
        self.node = node
        self._live: dict[str, tuple[type, Callable[[Any], None], ParamInfo]] = {}

    def declare(self, name: str, default: Any, description: str, setter: Callable[[Any], None],
                minimum: float | None = None, maximum: float | None = None, choices: tuple = ()) -> Any:
        value = declare(self.node, name, default, description + " (applied live)", read_only=False,
                        minimum=minimum, maximum=maximum, choices=choices)
        self._live[name] = (type(default), setter, ParamInfo(description, minimum, maximum, True, tuple(choices)))
        return value

    def activate(self) -> None:
        self.node.add_on_set_parameters_callback(self._on_set)

    def check(self, name: str, value: Any) -> str | None:
        """Why a value cannot be applied, or None."""
        if name not in self._live:
            return None  # not ours (read-only ones rclpy refuses itself)
        kind, _, info = self._live[name]
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if type(value) is not kind:
            return f"{name} must be {kind.__name__}, not {type(value).__name__}"
        why = check_value(info, value)
        return f"{name} {why}" if why else None

    def _on_set(self, params):
        from rcl_interfaces.msg import SetParametersResult

        for p in params:
            why = self.check(p.name, p.value)
            if why:
                return SetParametersResult(successful=False, reason=why)
        for p in params:
            if p.name in self._live:
                kind = self._live[p.name][0]
                self._live[p.name][1](kind(p.value))
                self.node.get_logger().info(f"parameter {p.name} set to {p.value!r}")
        return SetParametersResult(successful=True)


class DropCounter:
    """Counts dropped inputs by reason and logs them, each reason on its own throttle (the first
    of every reason always shows): never silent, never flooding."""

    def __init__(self, node: Node, throttle_s: float = 5.0) -> None:
        self._node = node
        self._throttle = throttle_s
        self._last: dict[str, float] = {}
        self.counts: Counter[str] = Counter()

    def drop(self, reason: str, detail: str) -> None:
        self.counts[reason] += 1
        now = time.monotonic()
        if now - self._last.get(reason, -1e9) >= self._throttle:
            self._last[reason] = now
            self._node.get_logger().error(f"dropped input ({reason}, {self.counts[reason]} so far): {detail}")

    def total(self) -> int:
        return sum(self.counts.values())


class StageTimer:
    """Processing time of a node's per-frame work; `summary()` is printed at shutdown (and read
    by `voxpose bench graph`).

    Bounded: the newest `capacity` samples live in a preallocated ring (80 kB at the
    default 10 000, 11 minutes at 15 Hz), so a node's memory does not grow with its uptime; the
    median and p95 are over those, the frame count and the maximum over every sample."""

    def __init__(self, name: str, capacity: int = 10_000) -> None:
        import numpy as np

        self.name = name
        self._ring = np.full(max(1, int(capacity)), np.nan)  # written now: its pages are resident from the start
        self.count = 0  # samples ever added
        self.max_s = 0.0

    def add(self, seconds: float) -> None:
        self._ring[self.count % len(self._ring)] = seconds
        self.count += 1
        self.max_s = max(self.max_s, seconds)

    @property
    def samples(self):
        """The samples kept (the newest `capacity`), oldest first."""
        import numpy as np

        n = len(self._ring)
        if self.count <= n:
            return self._ring[: self.count].copy()
        i = self.count % n
        return np.concatenate([self._ring[i:], self._ring[:i]])

    @contextmanager
    def measure(self) -> Iterator[None]:
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.add(time.perf_counter() - t0)

    def summary(self) -> str:
        if not self.count:
            return f"[{self.name}] timing: 0 frames"
        ms = sorted(1000.0 * self.samples)
        p95 = ms[min(len(ms) - 1, int(0.95 * len(ms)))]
        kept = "" if self.count <= len(ms) else f" (median and p95 of the last {len(ms)})"
        return (f"[{self.name}] timing: {counted(self.count, 'frame')}, median {ms[len(ms) // 2]:.2f} ms, p95 {p95:.2f} ms, "
                f"max {1000.0 * self.max_s:.2f} ms{kept}")

    def print_summary(self) -> None:
        print(self.summary(), file=sys.stderr, flush=True)  # printed: the context may be shut down


def _type_name(msg_type: Any) -> str:
    """pkg/Name of a message class."""
    return f"{msg_type.__module__.split('.')[0]}/{msg_type.__name__}"


def describe_node(node: Node) -> str:
    """What `--help` prints: the node's topics, services and parameters (from the declarations
    the node itself makes, with their defaults and descriptions)."""
    lines = [f"{node.get_fully_qualified_name()}: topics (relative names remap with --ros-args -r; a player's "
             "and a recorder's are their bag's):"]
    for sub in node.subscriptions:
        lines.append(f"  subscribes {sub.topic_name}  [{_type_name(sub.msg_type)}]")
    for pub in node.publishers:
        if pub.topic_name.endswith(("/rosout", "/parameter_events")):
            continue
        lines.append(f"  publishes  {pub.topic_name}  [{_type_name(pub.msg_type)}]")
    own = [s.srv_name for s in node.services if not s.srv_name.split("/")[-1].endswith(
        ("parameters", "parameters_atomically", "parameter_types", "get_type_description"))]
    if own:
        lines.append("services: " + ", ".join(own))
    names = sorted(n for n in node.list_parameters([], 0).names
                   if n not in ("use_sim_time", "start_type_description_service"))
    lines.append("parameters (--ros-args -p name:=value, or --params-file FILE):")
    for name, value, desc in zip(names, node.get_parameters(names), node.describe_parameters(names), strict=True):
        flag = " (read-only)" if desc.read_only else ""
        lines.append(f"  {name} = {value.value!r}{flag}: {desc.description}")
    return "\n".join(lines)


class StartError(RuntimeError):
    """A node that cannot do its job at all (a model file missing, say): raised from its
    constructor, it is one error line and exit code 1 (run_node), not a traceback."""


def run_node(factory: Callable[[], Node], args: list[str] | None = None) -> int:
    """rclpy init -> spin -> clean shutdown; exits 0 on Ctrl-C / SIGINT / external shutdown, 1
    (one error line) when the node raises StartError while it starts.
    With -h / --help (before or after --ros-args): print the node's topics and parameters and exit."""
    apply_defaults()
    argv = list(sys.argv if args is None else args)
    if "-h" in argv or "--help" in argv:
        rclpy.init(args=[a for a in argv if a not in ("-h", "--help")])
        try:
            described = factory()
            print(describe_node(described))
            described.destroy_node()
        except Exception as exc:  # noqa: BLE001 - the help must not end in a traceback
            print(f"cannot describe the node: {exc}", file=sys.stderr)
            return 2
        finally:
            rclpy.try_shutdown()
        return 0
    rclpy.init(args=argv)
    limit_threads()

    def hang_up(_signum, _frame):  # SIGHUP (a closed terminal): the same clean stop as Ctrl-C
        raise KeyboardInterrupt

    signal.signal(signal.SIGHUP, hang_up)
    # SIGUSR1 prints every thread's stack (faulthandler's C handler, which needs no GIL): the
    # supervisor sends it to a node that does not stop, before SIGKILL, so its log says where it hung
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    node: Node | None = None
    code = 0
    stop_watch = StopWatch(rclpy.ok)
    try:
        # the executor, made before the node: a SIGINT once the node is in the graph cannot land in
        # its constructor (seen in CI: an executor half made, a traceback from its __del__)
        executor = make_executor()
        node = factory()
        executor.add_node(node)
        while rclpy.ok():  # (the events executor's own spin() busy-waits in rclpy 7.1.6)
            executor.spin_once(timeout_sec=0.5)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except StartError as exc:
        print(f"error: {exc}", file=sys.stderr, flush=True)
        code = 1
    except Exception:
        if rclpy.ok():  # a real error
            raise
        # a SIGINT while the node was starting: rclpy's handler shut the context down under it (a
        # parameter being declared, the executor being made then fail): the same clean stop
    finally:
        # nothing may interrupt the cleanup (a second SIGINT landed in the line after this one, in CI:
        # a KeyboardInterrupt out of the cleanup, the node's closing figures never written) ...
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            signal.signal(sig, signal.SIG_IGN)
        stop_watch.cancel()
        watchdog = threading.Timer(SHUTDOWN_TIMEOUT_S, _shutdown_hung)  # ... nor may it hang for ever
        watchdog.daemon = True
        watchdog.start()
        # a teardown that hangs holding the GIL starves that thread too: faulthandler's own C
        # thread then prints every thread's stack (where it hung) and exits with code 1
        faulthandler.dump_traceback_later(SHUTDOWN_TIMEOUT_S + 2.0, exit=True)
        for _ in range(3):  # ... nor one that was already on its way (the recorder must close its bag)
            try:
                if node is not None:
                    node.destroy_node()
                if rclpy.ok():
                    rclpy.try_shutdown()
                break
            except KeyboardInterrupt:
                continue
        watchdog.cancel()
        faulthandler.cancel_dump_traceback_later()
    return code


# A node whose shutdown hangs (seen once: Fast DDS's participant teardown deadlocked with a
# discovery callback) exits anyway after this long, saying so.
SHUTDOWN_TIMEOUT_S = 10.0


def _shutdown_hung() -> None:
    import os

    print(f"shutdown did not finish within {SHUTDOWN_TIMEOUT_S:.0f} s (DDS teardown hung): exiting anyway",
          file=sys.stderr, flush=True)
    os._exit(0)
