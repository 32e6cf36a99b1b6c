"""The project's DDS defaults for every ROS process it starts (tests, demos, CI, the supervisor).

Discovery stays on this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) and Fast DDS uses the
project's profile: shared memory with a 16 MiB segment plus UDPv4 on 127.0.0.1 only. Each
process gets one BLAS thread.
"""

from __future__ import annotations

import os
from pathlib import Path

PROFILE_NAME = "fastdds_localhost_shm.xml"


def find_profile() -> Path | None:
    """The Fast DDS profile shipped in ros2_ws/config (found from VOXPOSE_ROOT or this checkout)."""
    candidates = []
    if os.environ.get("VOXPOSE_ROOT"):
        candidates.append(Path(os.environ["VOXPOSE_ROOT"]) / "ros2_ws" / "config" / PROFILE_NAME)
    here = Path(__file__).resolve()
    candidates += [p / "ros2_ws" / "config" / PROFILE_NAME for p in here.parents]
    for c in candidates:
        if c.is_file():
            return c
    return None


# The one definition of the environment every ROS process of the project gets unless the caller
# set it (the `voxpose` wrapper evals `python3 dds.py`, the launch file, the supervisor, tests).
DDS_DEFAULTS: dict[str, str] = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp"}
# one BLAS thread per process: the graph is several processes on few cores, and threaded BLAS on
# the tracker's small matrices was 7x slower (40 ms against 5.5 ms per frame)
BLAS_DEFAULTS: dict[str, str] = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}


def process_defaults() -> dict[str, str]:
    """DDS (with the shipped Fast DDS profile, when found) and BLAS-thread defaults."""
    out = dict(DDS_DEFAULTS)
    profile = find_profile()
    if profile is not None:
        out["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(profile)
    out.update(BLAS_DEFAULTS)
    return out


def ros_env(domain_id: int | None = None, base: dict[str, str] | None = None) -> dict[str, str]:
    """Environment for a child ROS process: the project's defaults unless already set.

    ``domain_id`` (tests give each test its own) always wins over the inherited ROS_DOMAIN_ID.
    """
    env = dict(os.environ if base is None else base)
    for key, value in process_defaults().items():
        env.setdefault(key, value)
    if domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(int(domain_id))
    env["PYTHONUNBUFFERED"] = "1"
    return env


def apply_defaults() -> None:
    """Put the defaults into this process's own environment (before rclpy.init)."""
    os.environ.update(ros_env())


# glibc's malloc serves an allocation above its mmap threshold (128 kB at first) with a fresh
# mmap, and returns freed memory above its trim threshold to the system: every received image
# (230 kB at 320x240 rgb8, 6.3 MB at 1088x1920) is then page-faulted in again. Measured here,
# receiving one through rclpy: 1.2 ms of CPU instead of 0.6 (320x240), 16 ms instead of 3.9
# (1088x1920). A node keeps up to the trim threshold of freed memory instead.
MALLOC_MMAP_THRESHOLD = 32 * 2**20
MALLOC_TRIM_THRESHOLD = 64 * 2**20


def tune_malloc() -> bool:
    """Raise this process's malloc mmap and trim thresholds (glibc mallopt) unless the
    environment sets them (MALLOC_MMAP_THRESHOLD_, MALLOC_TRIM_THRESHOLD_); False where there
    is no glibc."""
    import ctypes
    import ctypes.util

    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    m_trim_threshold, m_mmap_threshold = -1, -3  # <malloc.h>
    ok = True
    if "MALLOC_TRIM_THRESHOLD_" not in os.environ:
        ok = bool(mallopt(m_trim_threshold, MALLOC_TRIM_THRESHOLD)) and ok
    if "MALLOC_MMAP_THRESHOLD_" not in os.environ:
        ok = bool(mallopt(m_mmap_threshold, MALLOC_MMAP_THRESHOLD)) and ok
    return ok


def limit_blas_threads() -> None:
    """BLAS_DEFAULTS into this process's environment unless set: call before numpy is imported
    (a node started by `ros2 run` directly, without the wrapper)."""
    for key, value in BLAS_DEFAULTS.items():
        os.environ.setdefault(key, value)


# Domains a run of `voxpose process` / `demo` claims for a graph of its own: ROS 2's
# other safe range on Linux (0-101 and 215-232 keep Fast DDS's ports clear of the ephemeral
# range); the tests use 1-100.
CLAIM_DOMAINS = range(215, 233)


class DomainLease:
    """A ROS domain id held for one run: an exclusive lock on a file per id, released on close
    (or by the kernel when the process ends), so runs on one machine never share a graph."""

    def __init__(self, domain_id: int, fd: int | None = None) -> None:
        self.domain_id = domain_id
        self._fd = fd

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> DomainLease:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def lock_dir() -> Path:
    return Path(os.environ.get("VOXPOSE_LOCK_DIR") or os.environ.get("XDG_RUNTIME_DIR") or "/tmp") / "voxpose-domains"


def claim_domain(requested: int | None = None, candidates=CLAIM_DOMAINS) -> DomainLease:
    """The domain to run a graph on: `requested` when given (joining a given domain), else a free
    one of `candidates`, locked until the lease is closed. Raises RuntimeError when all are taken."""
    import fcntl

    if requested is not None:
        return DomainLease(int(requested))
    d = lock_dir()
    d.mkdir(parents=True, exist_ok=True)
    for dom in candidates:
        fd = os.open(d / f"{dom}.lock", os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        return DomainLease(dom, fd)
    raise RuntimeError(f"every ROS domain of {candidates.start}-{candidates.stop - 1} is taken by another "
                       f"voxpose run on this machine (locks in {d}); pass --domain-id to join one")


def main() -> None:
    """`python3 dds.py`: the defaults the environment lacks, as shell exports (for the wrapper)."""
    import shlex

    for key, value in process_defaults().items():
        if key not in os.environ:
            print(f"export {key}={shlex.quote(value)}")
    print("export PYTHONUNBUFFERED=1")


if __name__ == "__main__":
    main()
