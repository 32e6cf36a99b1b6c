"""Helpers for tests that cross processes: unique ROS domains, node processes, a probe node."""

from __future__ import annotations

import ast
import itertools
import os
import signal
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

from voxpose_common.dds import DomainLease, apply_defaults, claim_domain, ros_env

# Network rule: discovery stays on this machine for this process and every child.
apply_defaults()

ROOT = Path(__file__).resolve().parents[1]
_domains = itertools.count()
TEST_DOMAINS = range(1, 101)  # process / demo claim 215-232; tests keep to 1-100
_leases: list[DomainLease] = []


def next_domain_id() -> int:
    """A ROS_DOMAIN_ID of 1..100 that no other test run on this machine holds: claimed with the same
    lock files as `process` runs (voxpose_common.dds.claim_domain), starting at an offset spread by
    process id, and held until `release_domains()` (each test's teardown)."""
    start = (os.getpid() * 7 + next(_domains)) % len(TEST_DOMAINS)
    order = range(TEST_DOMAINS.start + start, TEST_DOMAINS.stop)
    lease = None
    for candidates in (order, range(TEST_DOMAINS.start, TEST_DOMAINS.start + start)):
        if len(candidates):
            try:
                lease = claim_domain(None, candidates)
                break
            except RuntimeError:
                continue
    if lease is None:
        raise RuntimeError("every ROS domain of 1-100 is held by another test run on this machine")
    _leases.append(lease)
    return lease.domain_id


def release_domains() -> None:
    """Give back every domain this process claimed for the test that ends."""
    while _leases:
        _leases.pop().close()




def executable(pkg: str, exe: str) -> Path:
    """Resolve an executable the way `ros2 run PKG EXE` does (the supervisor's resolution)."""
    from voxpose_tools.supervisor import executable as resolve

    return Path(resolve(pkg, exe))


class NodeProcess:
    """A ROS node in its own process, with the project's DDS defaults and a given domain."""

    def __init__(self, cmd: list[str], domain: int, log_path: Path) -> None:
        self.log_path = log_path
        self._log = open(log_path, "wb")  # noqa: SIM115 - closed in stop()
        self.proc = subprocess.Popen(cmd, env=ros_env(domain), stdout=self._log, stderr=subprocess.STDOUT,
                                     start_new_session=True)

    def output(self) -> str:
        self._log.flush()
        return self.log_path.read_text(errors="replace")

    def interrupt(self, timeout: float = 15.0) -> int:
        """SIGINT (as Ctrl-C) and wait; returns the exit code (kills on timeout, returns -9)."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
                return -9
        return self.proc.returncode

    def stop(self) -> None:
        self.interrupt()
        self._log.close()




class Probe:
    """An rclpy node in the test process, in its own context and domain."""

    def __init__(self, domain: int) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node("test_probe", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_until(self, cond: Callable[[], bool], timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if cond():
                return True
            self.executor.spin_once(timeout_sec=0.05)
        return cond()

    def node_names(self) -> set[str]:
        from voxpose_tools.supervisor import qualified_node_names

        return qualified_node_names(self.node)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.shutdown(context=self.context)




PACKAGES = sorted(p.parent.name for p in (ROOT / "src").glob("*/package.xml"))


def console_scripts(pkg: str) -> list[str]:
    """Executable names declared in a package's setup.py (read as text, not run)."""
    setup = ROOT / "src" / pkg / "setup.py"
    if not setup.exists():
        return []
    names = []
    for node in ast.walk(ast.parse(setup.read_text())):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and " = " in node.value and ":" in node.value:
            names.append(node.value.split(" = ")[0].strip())
    return names


NODE_EXECUTABLES = [(pkg, exe) for pkg in PACKAGES for exe in console_scripts(pkg)]


PAPER_YAML = ROOT / "ros2_ws" / "config" / "paper.yaml"


def paper_params(path: Path, extra: dict | None = None) -> Path:
    """A parameters file at `path`: the paper's pipeline (ros2_ws/config/paper.yaml: Horprasert and
    `ekf`), for the tests of the graph's plumbing that live timing would blur with the default's
    person model and fit, with `extra` (node -> parameters) after it."""
    import yaml

    text = PAPER_YAML.read_text()
    if extra:
        text += yaml.safe_dump({node: {"ros__parameters": p} for node, p in extra.items()})
    path.write_text(text)
    return path
