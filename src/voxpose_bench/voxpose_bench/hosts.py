"""Hosts on one machine: Linux network namespaces joined by veth links to a bridge that
lives in a namespace of its own, so that a test or benchmark can run the graph across "hosts"
over DDS without a packet leaving the machine.

Every link is made inside the namespaces (`ip -n NS link add ... peer ... netns BRIDGE`); nothing
is attached to the machine's own interfaces or its root namespace. A host's processes run under
`ip netns exec` (which execs the command: the pid, and so signals, are the node's own).

Discovery between hosts without multicast: every process keeps
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and lists the other hosts in ROS_STATIC_PEERS (unicast
discovery to exactly those addresses), with the project's Fast DDS profile for hosts
(`ros2_ws/config/fastdds_hosts.xml`: UDPv4 only; shared memory would not cross real machines).
The same environment, with real addresses, is what a deployment sets on each machine.
"""

from __future__ import annotations

import os
import re
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

from voxpose_common.dds import apply_defaults, find_profile
from voxpose_common.stamps import stamp_to_ns
from voxpose_tools.supervisor import GraphWatcher, NodeSpec, executable

HOSTS_PROFILE = "fastdds_hosts.xml"
PREFIX = "vxp"


def hosts_profile() -> Path | None:
    """The Fast DDS profile for graphs across hosts, shipped beside the localhost one."""
    local = find_profile()
    return local.parent / HOSTS_PROFILE if local is not None and (local.parent / HOSTS_PROFILE).is_file() else None


def host_env(peers: list[str]) -> dict[str, str]:
    """What a host's ROS processes need on top of the project's defaults: unicast discovery of
    the other hosts (no multicast) and the UDP-only profile."""
    env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_STATIC_PEERS": ";".join(peers)}
    profile = hosts_profile()
    if profile is not None:
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(profile)
    return env


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=check, timeout=30)


def available() -> str | None:
    """Why namespaces cannot be made here (not root, no `ip`), or None."""
    if os.geteuid() != 0:
        return "network namespaces need root"
    try:
        r = _ip("netns", "list", check=False)
    except (FileNotFoundError, subprocess.TimeoutExpired) as exc:
        return f"no usable `ip` command: {exc}"
    return None if r.returncode == 0 else f"`ip netns` fails: {r.stderr.strip()}"


def sweep_stale() -> list[str]:
    """Delete the namespaces of earlier runs whose process has gone (a run killed with SIGKILL
    cannot clean up); returns their names."""
    gone = []
    for line in _ip("netns", "list", check=False).stdout.splitlines():
        name = line.split()[0] if line.strip() else ""
        m = re.fullmatch(rf"{PREFIX}(\d+)-\w+", name)
        if m and not Path(f"/proc/{m[1]}").exists():
            _ip("netns", "del", name, check=False)
            gone.append(name)
    return gone


@dataclass
class HostNet:
    """Namespaces for `hosts`, on 10.<net>.0.0/24 behind one bridge; a context manager that
    removes every namespace (and with them the links) whatever happens."""

    hosts: list[str]
    net: int = 213
    addresses: dict[str, str] = field(default_factory=dict)
    _made: list[str] = field(default_factory=list)

    def ns(self, host: str) -> str:
        return f"{PREFIX}{os.getpid()}-{host}"

    @property
    def bridge_ns(self) -> str:
        return self.ns("bridge")

    def __enter__(self) -> HostNet:
        why = available()
        if why:
            raise RuntimeError(why)
        sweep_stale()
        try:
            self._add(self.bridge_ns)
            _ip("-n", self.bridge_ns, "link", "add", "br0", "type", "bridge")
            _ip("-n", self.bridge_ns, "link", "set", "br0", "up")
            for i, host in enumerate(self.hosts):
                ns = self.ns(host)
                self._add(ns)
                port = f"p{i}"
                # both ends made here: eth0 inside the host, its peer inside the bridge's namespace
                _ip("-n", ns, "link", "add", "eth0", "type", "veth", "peer", "name", port, "netns", self.bridge_ns)
                addr = f"10.{self.net}.0.{i + 1}"
                _ip("-n", ns, "addr", "add", f"{addr}/24", "dev", "eth0")
                _ip("-n", ns, "link", "set", "lo", "up")
                _ip("-n", ns, "link", "set", "eth0", "up")
                _ip("-n", self.bridge_ns, "link", "set", port, "master", "br0", "up")
                self.addresses[host] = addr
        except BaseException:
            self.close()
            raise
        return self

    def _add(self, ns: str) -> None:
        _ip("netns", "add", ns)
        self._made.append(ns)

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        for ns in reversed(self._made):
            _ip("netns", "del", ns, check=False)
        self._made.clear()

    def peers(self, host: str) -> list[str]:
        return [a for h, a in self.addresses.items() if h != host]

    def env(self, host: str) -> dict[str, str]:
        return host_env(self.peers(host))

    def prefix(self, host: str) -> list[str]:
        """Run a command on the host."""
        return ["ip", "netns", "exec", self.ns(host)]

    def set_link(self, host: str, up: bool) -> None:
        """Cut (or restore) the host's link: its port on the bridge goes down (up)."""
        _ip("-n", self.bridge_ns, "link", "set", f"p{self.hosts.index(host)}", "up" if up else "down")


# -- the graph across hosts ------------------------------------------------------------------
CAMERA_HOSTS = ("cam_a", "cam_b")
CORE_HOST, ROBOT_HOST = "core", "robot"
READY_S = 60.0


@dataclass
class HostLayout:
    """Which node runs on which host: each camera host plays its cameras and segments them;
    carving and the tracker run on the core host; the robot host only records the pose."""

    cameras: dict[str, list[str]]  # camera host -> its cameras

    @staticmethod
    def split(camera_names: list[str], hosts: tuple[str, ...] = CAMERA_HOSTS) -> HostLayout:
        """The rig's cameras dealt to the camera hosts in order, as evenly as they go."""
        per = -(-len(camera_names) // len(hosts))
        return HostLayout({h: camera_names[i * per:(i + 1) * per] for i, h in enumerate(hosts)})

    @property
    def hosts(self) -> list[str]:
        return [*self.cameras, CORE_HOST, ROBOT_HOST]


def graph_specs(graph, layout: HostLayout, net: HostNet, bag: Path, out: Path, player_args: list[str]):
    """The supervisor graph's nodes, each on its host (prefix and environment), the robot's
    subscriber (writing `out`), and one player per camera host (its cameras' image topics);
    returns (stage specs, player specs)."""
    where = {f"/{cam}/segmentation": host for host, cams in layout.cameras.items() for cam in cams}
    stages = []
    for spec in graph.specs():
        host = where.get(spec.name, CORE_HOST)
        stages.append(NodeSpec(spec.name, net.prefix(host) + spec.cmd, net.env(host)))
    stages.append(robot_spec(net, out))
    players = []
    for host, cams in layout.cameras.items():
        topics = "[" + ",".join(f"'{graph.rig.camera(c).image_topic}'" for c in cams) + "]"
        players.append(NodeSpec(f"/{host}/bag_player", net.prefix(host) + [
            executable("voxpose_tools", "bag_player"), "--ros-args", "-r", f"__ns:=/{host}", "-p", f"bag:={bag.resolve()}",
            "-p", f"topics:={topics}", "-p", "wait_for_subscribers:=30.0", *player_args], net.env(host)))
    return stages, players


def ready_cmd(net: HostNet, host: str, nodes: list[str], subscribed: list[str], timeout: float = READY_S) -> list[str]:
    """A command that runs on `host` and exits 0 once it sees every node and a subscriber on
    every topic (discovery across the hosts has finished), 1 on timeout, saying what is missing."""
    import sys

    return net.prefix(host) + [sys.executable, "-m", "voxpose_bench.hosts", "wait", "--timeout", str(timeout),
                               "--nodes", *nodes, "--subscribed", *subscribed]


def robot(out: Path) -> int:
    """What a robot stack does: subscribe to the pose (reliable) and use it; here, one JSON line
    per pose (stamp, state, cameras used, joints) appended to `out`, until Ctrl-C / SIGTERM."""
    import json
    import signal

    import rclpy
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    from voxpose_msgs.msg import BodyPose

    rclpy.init()
    node = rclpy.create_node("robot")
    f = open(out, "a")  # noqa: SIM115 - closed below, after the last pose

    def on_pose(m) -> None:
        joints = {n: [p.x, p.y, p.z] for n, p in zip(m.joint_names, m.joint_positions, strict=True)}
        f.write(json.dumps({"stamp": stamp_to_ns(m.header.stamp), "state": int(m.tracking_state),
                            "cameras": int(m.cameras_used), "joints": joints}) + "\n")
        f.flush()

    node.create_subscription(BodyPose, "/voxpose/body_pose", on_pose,
                             QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE))
    def stop(_signum, _frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, stop)
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        f.close()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def robot_spec(net: HostNet, out: Path):
    """The robot host's subscriber (see robot())."""
    import sys

    return NodeSpec("/robot", net.prefix(ROBOT_HOST) + [sys.executable, "-m", "voxpose_bench.hosts", "robot",
                                                        "--out", str(out)], net.env(ROBOT_HOST))


def read_robot(out: Path) -> list[dict]:
    import json

    if not out.exists():
        return []
    lines = out.read_text().splitlines()
    return [json.loads(x) for x in lines if x.endswith("}")]


def main(argv: list[str] | None = None) -> int:
    """`python -m voxpose_bench.hosts wait --nodes N... --subscribed T...` or `robot --out F`
    (each run inside a host)."""
    import argparse

    ap = argparse.ArgumentParser(prog="voxpose_bench.hosts")
    ap.add_argument("what", choices=["wait", "robot"])
    ap.add_argument("--nodes", nargs="*", default=[])
    ap.add_argument("--subscribed", nargs="*", default=[])
    ap.add_argument("--timeout", type=float, default=READY_S)
    ap.add_argument("--out", help="robot: the JSON lines file")
    args = ap.parse_args(argv)
    apply_defaults()
    if args.what == "robot":
        return robot(Path(args.out))
    watcher = GraphWatcher(None)
    try:
        missing = watcher.wait_for_nodes(args.nodes, args.timeout)
        missing += watcher.wait_for_subscribers(args.subscribed, args.timeout)
    finally:
        watcher.close()
    if missing:
        print(f"not seen from this host: {missing}", flush=True)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
