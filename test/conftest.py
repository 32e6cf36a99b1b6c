"""Fixtures for tests that cross processes: unique ROS domains, node processes, a probe node."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from graph_helpers import NodeProcess, Probe, next_domain_id, release_domains


@pytest.fixture(autouse=True)
def _domains_released() -> Iterator[None]:
    """The ROS domains a test claimed are given back when it ends (its processes are gone by then)."""
    yield
    release_domains()


@pytest.fixture
def domain_id() -> int:
    return next_domain_id()


@pytest.fixture
def start_node(tmp_path: Path) -> Iterator[Callable[..., NodeProcess]]:
    procs: list[NodeProcess] = []

    def _start(cmd: list[str], domain: int, name: str = "node") -> NodeProcess:
        p = NodeProcess([str(c) for c in cmd], domain, tmp_path / f"{name}-{len(procs)}.log")
        procs.append(p)
        return p

    yield _start
    for p in procs:
        p.stop()


@pytest.fixture
def probe(domain_id: int) -> Iterator[Probe]:
    p = Probe(domain_id)
    yield p
    p.close()
