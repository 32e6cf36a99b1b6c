"""Bag player node: a rosbag2 (mcap or sqlite3, read with rosbags) -> rclpy publishers.

Parameters: bag, rate (1.0 = original timing; 0 = unpaced), loop, start_offset (s), topics
(empty = all), publish_clock, reliable (publish reliably whatever the bag's QoS),
wait_for_subscribers (s to wait until every topic has a subscriber before starting), exit_when_done,
restamp_loops (each loop's header stamps shifted by the bag's length, so that they keep increasing),
stamp_offset (s added to every header stamp: a host whose clock is off), start_at (the wall-clock
time the first pass starts: players on several hosts together),
settle (s to wait after the subscribers appear: best-effort data sent before discovery has finished
on the subscribers' side is lost), pace_topic (hold frame sets back until the graph's output on it
catches up: voxpose_tools.pacing), report (a JSON file written at the end: what was played).

A bag that cannot be read to its end (a corrupt chunk) stops the playback: the error names the
file and what was not played, and the player exits with code 2 (exit_when_done).
"""

from __future__ import annotations

import json
import os
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import rclpy
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from voxpose_common.bag_io import corrupt_file, open_reader
from voxpose_common.breakdown import TRACE_ENV, Breakdown
from voxpose_common.params import param
from voxpose_common.ros_node import DropCounter, declare_params, run_node
from voxpose_common.stamps import cdr_header_stamp_ns, ns_to_sec_nanosec, stamp_to_ns
from voxpose_tools.pacing import FrameSets, Pacer, stall_limit
from voxpose_tools.ros_types import message_class, qos_from_bag

FAILED = threading.Event()  # the bag could not be played to its end: the exit code is 2


@dataclass
class PlayerParams:
    """The bag player's parameters."""

    bag: str = param("", "rosbag2 folder to play")
    rate: float = param(1.0, "playback rate factor (0: no pacing)")
    loop: bool = param(False, "start again at the end")
    start_offset: float = param(0.0, "seconds into the bag to start at")
    topics: list = param([""], "topics to play (empty: all)")
    publish_clock: bool = param(False, "publish /clock from the bag time")
    wait_for_subscribers: float = param(0.0, "seconds to wait for a subscriber on every topic")
    settle: float = param(0.0, "seconds to wait after that, for discovery to finish on the subscribers' side "
                               "(best-effort data sent before it is lost)")
    reliable: bool = param(False, "publish every topic reliably (else the bag's QoS)")
    exit_when_done: bool = param(False, "shut down when playback ends")
    restamp_loops: bool = param(False, "when looping, shift each pass's header stamps by the bag's length, so that "
                                       "stamps keep increasing")
    start_at: float = param(0.0, "wall-clock time (Unix seconds) at which the first pass starts, after the waits "
                                  "(0: at once): players on several hosts start together")
    stamp_offset: float = param(0.0, "seconds added to every header stamp (a camera host whose clock is off, for "
                                     "tests of synchronisation across hosts)")
    pace_topic: str = param("", "hold frame sets back until the graph's output on this topic (header stamps) has "
                                "caught up with the set pace_window sets before (empty: no pacing)")
    pace_type: str = param("voxpose_msgs/msg/BodyPose", "the message type on pace_topic (with a header)")
    pace_window: int = param(4, "frame sets played ahead of the newest one the graph has output for, sets",
                             minimum=1)
    pace_free: int = param(0, "the first frame sets, never held back (segmentation's training frames give no "
                              "output), sets", minimum=0)
    pace_timeout: float = param(10.0, "shortest time without an output after which the graph is taken to have "
                                      "stalled and sets go without waiting until the next output, s (3 times the "
                                      "longest gap between two outputs when that is longer)", minimum=0.1)
    report: str = param("", "JSON file written when playback ends: messages played and in the bag, the frame sets' "
                            "stamps, pacing, the error that stopped it (empty: none)")


class BagPlayer(Node):
    """Publishes the bag's messages as serialized CDR (no re-serialization) on their topics."""

    def __init__(self) -> None:
        super().__init__("bag_player")
        p = declare_params(self, PlayerParams)
        self.bag, self.rate, self.loop, self.start_offset = p.bag, p.rate, p.loop, p.start_offset
        self.topics = [t for t in p.topics if t]
        self.publish_clock, self.wait_s, self.settle_s = p.publish_clock, p.wait_for_subscribers, p.settle
        self.reliable, self.exit_when_done, self.restamp_loops = p.reliable, p.exit_when_done, p.restamp_loops
        self.stamp_offset, self.report_path, self.start_at = p.stamp_offset, p.report, p.start_at
        self.loop_index = 0
        self.drops = DropCounter(self)
        self.published = 0
        self.total = 0  # messages of the played topics in the bag (each pass)
        self.error = ""  # why playback stopped before the bag's end
        self.sets = FrameSets()
        # with $VOXPOSE_TRACE_DIR (the graph benchmark): when each stamped message was published
        self.trace = Breakdown("bag_player", capacity=100_000) if os.environ.get(TRACE_ENV) else None
        self.pacer: Pacer | None = None
        if p.pace_topic:
            self.pacer = Pacer(p.pace_window, p.pace_free, p.pace_timeout)
            self.create_subscription(message_class(p.pace_type), p.pace_topic, self._on_output,
                                     QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
        self._pubs: dict = {}  # topic -> publisher
        self.done = threading.Event()
        self.clock_pub = self.create_publisher(Clock, "/clock", 10) if self.publish_clock else None
        if not self.bag:
            self.get_logger().error("no 'bag' parameter: nothing to play")
            return
        self._thread = threading.Thread(target=self._play_safe, daemon=True)
        self._thread.start()

    def _wait_until(self, wall_s: float) -> None:
        """Sleep until the wall clock reads `wall_s` (a late start is said, not waited for)."""
        late = time.time() - wall_s
        if late > 0:
            self.get_logger().warn(f"start_at was {late:.1f} s ago when the player was ready: playing at once")
        while rclpy.ok(context=self.context) and (left := wall_s - time.time()) > 0:
            time.sleep(min(0.05, left))

    def _on_output(self, msg) -> None:
        if self.pacer is not None:
            self.pacer.output(stamp_to_ns(msg.header.stamp))

    def _play_safe(self) -> None:
        try:
            while rclpy.ok(context=self.context):
                self._play_once()
                if not self.loop:
                    break
                self.loop_index += 1
        except Exception as exc:  # noqa: BLE001 - a corrupt or missing bag is reported, never a crash
            self._failed(exc)
        finally:
            if not self.error:
                sets = f" in {len(self.sets.stamps)} frame sets" if self.sets.stamps else ""
                self.get_logger().info(f"playback finished: {self.published} of {self.total} messages{sets}, "
                                       f"{self.drops.total()} dropped" + self._pacing_summary())
            self._write_report()
            self.done.set()
            if self.exit_when_done:
                rclpy.try_shutdown(context=self.context)

    def _failed(self, exc: Exception) -> None:
        """Playback stopped by an unreadable bag: one line naming the file and what was not played."""
        FAILED.set()
        detail = "".join(str(exc).strip().splitlines()[:1]) or type(exc).__name__
        bad = corrupt_file(self.bag)
        where = str(bad) if bad is not None else self.bag
        self.error = (f"cannot read {where}: {detail}: played {self.published} of {self.total} messages; "
                      f"{max(self.total - self.published, 0)} not played")
        self.get_logger().error(f"playback failed: {self.error}")

    def _pacing_summary(self) -> str:
        if self.pacer is None:
            return ""
        return (f"; held back {self.pacer.held_s:.1f} s for the graph, {self.pacer.timeouts} times released after "
                f"no output for a while")

    def _write_report(self) -> None:
        if not self.report_path:
            return
        pacer = self.pacer
        report = {"bag": self.bag, "messages_total": self.total, "messages_played": self.published,
                  "frame_sets": self.sets.stamps, "error": self.error,
                  "pace_timeouts": pacer.timeouts if pacer else 0, "held_s": pacer.held_s if pacer else 0.0}
        try:
            Path(self.report_path).write_text(json.dumps(report))
        except OSError as exc:
            self.get_logger().error(f"cannot write the report {self.report_path}: {exc}")

    def _play_once(self) -> None:
        with open_reader(self.bag) as reader:
            conns = [c for c in reader.connections if not self.topics or c.topic in self.topics]
            missing = set(self.topics) - {c.topic for c in conns}
            if missing:
                self.get_logger().warn(f"topics not in the bag: {sorted(missing)}")
            pubs = self._pubs  # made on the first pass, reused by every loop (never one per pass)
            for c in conns:
                if c.topic not in pubs:
                    try:
                        cls = message_class(c.msgtype)
                    except (ImportError, AttributeError, ValueError) as exc:
                        self.drops.drop("unknown_type", f"{c.topic} [{c.msgtype}]: {exc}")
                        continue
                    qos = qos_from_bag(getattr(c.ext, "offered_qos_profiles", None))
                    if self.reliable:  # lossless: the player waits for slow subscribers
                        qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
                    pubs[c.topic] = self.create_publisher(cls, c.topic, qos)
            self._wait_for_subscribers(pubs)
            if self.settle_s > 0 and self.loop_index == 0:
                time.sleep(self.settle_s)
            if self.start_at > 0 and self.loop_index == 0:
                self._wait_until(self.start_at)
            t_bag0 = reader.start_time + int(self.start_offset * 1e9)
            t_wall0 = None  # set at the first message: opening and indexing a bag can take a second
            shift = self.loop_index * (reader.end_time - reader.start_time + 10**9 // 15) if self.restamp_loops else 0
            shift += round(self.stamp_offset * 1e9)
            classes = {c.topic: message_class(c.msgtype) for c in conns if c.topic in pubs}
            # the frame sets are counted for pacing and the report only (a looping soak keeps none)
            stamped = ({t for t, cls in classes.items() if _has_header(cls)}
                       if self.pacer or self.report_path or self.trace else set())
            self.total += sum(c.msgcount for c in conns if c.topic in pubs)
            for conn, t, raw in reader.messages(connections=[c for c in conns if c.topic in pubs], start=t_bag0):
                if not rclpy.ok(context=self.context):
                    return
                if conn.topic in stamped:
                    self._pace(conn.topic, raw, shift)
                if t_wall0 is None:
                    t_wall0 = time.monotonic() - ((t - t_bag0) / 1e9 / self.rate if self.rate > 0 else 0.0)
                if self.rate > 0:
                    delay = (t - t_bag0) / 1e9 / self.rate - (time.monotonic() - t_wall0)
                    if delay > 0:
                        time.sleep(delay)
                if self.clock_pub is not None:
                    clk = Clock()
                    clk.clock.sec, clk.clock.nanosec = ns_to_sec_nanosec(t)
                    self.clock_pub.publish(clk)
                if shift:
                    raw = _restamped(raw, classes[conn.topic], shift)
                t_pub = time.monotonic()
                pubs[conn.topic].publish(bytes(raw))
                self.published += 1
                if self.trace is not None and conn.topic in stamped:
                    self.trace.frame(cdr_header_stamp_ns(raw) or 0, t_pub)

    def _wait_for_subscribers(self, pubs: dict) -> None:
        if self.wait_s <= 0:
            return
        end = time.monotonic() + self.wait_s
        while time.monotonic() < end and rclpy.ok(context=self.context):
            waiting = [t for t, p in pubs.items() if p.get_subscription_count() == 0]
            if not waiting:
                return
            time.sleep(0.05)
        self.get_logger().warn(f"starting without subscribers on {[t for t, p in pubs.items() if p.get_subscription_count() == 0]}")

    def _pace(self, topic: str, raw: bytes, shift: int) -> None:
        """Count the message into its frame set; the first of a set waits for the graph (pacing)."""
        stamp = cdr_header_stamp_ns(raw)
        if stamp is None:
            return
        index, new = self.sets.add(topic, stamp + shift)
        pacer = self.pacer
        if not new or pacer is None:
            return
        timeouts = pacer.timeouts
        pacer.wait_before(index, self.sets, stop=lambda: not rclpy.ok(context=self.context))
        if pacer.timeouts > timeouts:
            self.get_logger().warn(f"no output from the graph for {stall_limit(pacer.timeout_s, pacer.longest_gap_s):.0f}"
                                   f" s: frame set {index} and the next go without waiting until it gives one "
                                   f"({pacer.timeouts} times so far)")


    def destroy_node(self) -> None:
        if self.trace is not None:
            self.trace.save_trace()
        super().destroy_node()


def _has_header(cls) -> bool:
    """The message's first field is a std_msgs/Header."""
    fields = list(cls.get_fields_and_field_types().items())
    return bool(fields) and fields[0] == ("header", "std_msgs/Header")


def _restamped(raw: bytes, cls, shift_ns: int) -> bytes:
    """The serialized message with header.stamp moved by shift_ns (messages without a header as they are)."""
    from rclpy.serialization import deserialize_message, serialize_message

    msg = deserialize_message(bytes(raw), cls)
    if not hasattr(msg, "header"):
        return raw
    ns = stamp_to_ns(msg.header.stamp) + shift_ns
    msg.header.stamp.sec, msg.header.stamp.nanosec = ns_to_sec_nanosec(ns)
    return serialize_message(msg)


def main(args: list[str] | None = None) -> int:
    code = run_node(BagPlayer, args)
    return 2 if FAILED.is_set() else code


if __name__ == "__main__":
    raise SystemExit(main())
