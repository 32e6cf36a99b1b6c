"""Bag recorder node: chosen topics -> an mcap rosbag2 (rosbags writer), with their QoS.

Parameters: output (rosbag2 folder to create), topics (names to record; they are subscribed as
soon as a publisher appears in the graph, with a QoS compatible with it), storage (mcap|sqlite3).
Messages are stored as received (serialized CDR), stamped with the receive time.

Status: every 0.5 s a diagnostic_msgs/DiagnosticArray on `diagnostics` (REP 107's topic) whose
one status, named `bag_recorder: <output>`, holds the count of messages written per topic, so a
caller (`voxpose process`) can wait until everything it saw published is in the bag before
stopping the graph.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from functools import partial
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from voxpose_common.bag_io import BagWriter
from voxpose_common.params import param
from voxpose_common.ros_node import DropCounter, declare_params, run_node
from voxpose_tools.ros_types import message_class

STATUS_PERIOD_S = 0.5


def status_message(output: str, counts: dict[str, int]) -> DiagnosticStatus:
    """The recorder's status: one key per recorded topic, its count of messages written."""
    return DiagnosticStatus(level=DiagnosticStatus.OK, name=f"bag_recorder: {output}", message="recording",
                            hardware_id="", values=[KeyValue(key=t, value=str(n)) for t, n in sorted(counts.items())])


def recorded_counts(array: DiagnosticArray, output: str) -> dict[str, int] | None:
    """The counts from a DiagnosticArray if it holds this recorder's status, else None."""
    for st in array.status:
        if st.name == f"bag_recorder: {output}":
            return {kv.key: int(kv.value) for kv in st.values}
    return None


@dataclass
class RecorderParams:
    """The bag recorder's parameters."""

    output: str = param("", "rosbag2 folder to write (must not exist)")
    topics: list = param([""], "topics to record")
    storage: str = param("mcap", "storage plugin: mcap or sqlite3")


class BagRecorder(Node):
    """Records the given topics until shut down; closes the bag cleanly on SIGINT."""

    def __init__(self) -> None:
        super().__init__("bag_recorder")
        p = declare_params(self, RecorderParams)
        self.output, self.topics, self.storage = p.output, [t for t in p.topics if t], p.storage
        self.drops = DropCounter(self)
        self.counts: dict[str, int] = {}
        self.writer: BagWriter | None = None
        self.subs: dict[str, object] = {}
        if not self.output or not self.topics:
            self.get_logger().error("set 'output' and 'topics' to record anything")
            return
        if Path(self.output).exists():
            self.get_logger().error(f"output {self.output} exists: not overwriting it")
            return
        self.writer = BagWriter(self.output, storage=self.storage).__enter__()
        self.create_timer(0.1, self._discover)
        self.status_pub = self.create_publisher(DiagnosticArray, "diagnostics", 10)
        self.create_timer(STATUS_PERIOD_S, self._publish_status)
        self.get_logger().info(f"recording {self.topics} into {self.output}")

    def _discover(self) -> None:
        types = dict(self.get_topic_names_and_types())
        for topic in self.topics:
            if topic in self.subs or topic not in types:
                continue
            typename = types[topic][0]
            infos = self.get_publishers_info_by_topic(topic)
            reliable = bool(infos) and all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
            # latched topics (/tf_static): what was published before the subscription is recorded too
            latched = bool(infos) and all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
            qos = (QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE) if reliable
                   else QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))
            if latched:
                qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
            try:
                cls = message_class(typename)
                if self.writer is None:
                    return
                self.writer.add_topic(topic, typename, reliable=reliable, latched=latched)
            except Exception as exc:  # noqa: BLE001 - unknown type: reported, others still recorded
                self.drops.drop("unknown_type", f"{topic} [{typename}]: {exc}")
                self.subs[topic] = None
                continue
            self.counts[topic] = 0
            self.subs[topic] = self.create_subscription(cls, topic, partial(self._on_msg, topic), qos, raw=True)

    def _publish_status(self) -> None:
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [status_message(self.output, self.counts)]
        self.status_pub.publish(msg)

    def _on_msg(self, topic: str, data: bytes) -> None:
        if self.writer is None:  # closed: shutting down
            return
        self.writer.write_raw(topic, self.get_clock().now().nanoseconds, data)
        self.counts[topic] += 1

    def destroy_node(self) -> None:
        if self.writer is not None:
            self.writer.__exit__(None, None, None)
            self.writer = None
            # the context may already be shut down (Ctrl-C): print rather than log to /rosout
            print(f"[bag_recorder] bag {self.output} closed: {self.counts}", file=sys.stderr, flush=True)
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run_node(BagRecorder, args)


if __name__ == "__main__":
    raise SystemExit(main())
