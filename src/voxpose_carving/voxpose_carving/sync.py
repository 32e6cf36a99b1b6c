"""Approximate-time synchronisation of N silhouette streams (message_filters cannot be installed).

Semantics of message_filters' Python ApproximateTimeSynchronizer: each stream keeps its newest
`queue_size` messages by stamp; when a message arrives, the candidates of every other stream
within `slop` of it are tried, nearest first, and the first combination whose stamps span less
than `slop` is emitted and removed from the queues. Added here:
- messages older than the last emitted set are stale: dropped and counted;
- a message pushed out of a full queue without being used is counted as dropped;
- k-of-N: a stream from which nothing has arrived for `stall_timeout` (arrival time) is stalled;
  while at least `min_streams` are live, sets over the live streams alone are emitted (and say
  so). A stalled stream is live again as soon as a message arrives. A stream that is merely late
  (its stamps behind the others', still arriving) is not stalled: its sets still complete;
- a clock jump: a stream whose stamp goes back by more than `clock_jump` from its own newest (a
  camera host's clock corrected, a recording restarted) resets the synchroniser (queues, held
  sets, the last emitted stamp), counted as `clock_jumps`, so that sets complete again at once
  instead of every message being stale until the stamps catch up. A smaller step back is an
  out-of-order message: stale as before.
Stamps and arrival times are integer nanoseconds; arrival defaults to the stamp (for tests).

ordered=True (offline processing): sets are released in stamp order. A completed set is held
while an older queued message could still complete its own set (some live stream has not yet
delivered past it); once every such stream has, the older messages are dropped and the set is
released. Streams are assumed to deliver in stamp order each. Costs up to one frame of latency;
loses nothing when the streams merely lag one another.
"""

from __future__ import annotations

import itertools
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any


@dataclass
class SyncedSet:
    stamp_ns: int  # the newest stamp of the set
    messages: dict[str, Any]  # stream name -> message
    stamps: dict[str, int]

    @property
    def streams(self) -> list[str]:
        return list(self.messages)


@dataclass
class ApproximateTimeSync:
    names: Sequence[str]
    queue_size: int = 10
    slop_ns: int = 20_000_000
    min_streams: int | None = None
    stall_timeout_ns: int = 500_000_000
    ordered: bool = False
    clock_jump_ns: int = 1_000_000_000
    counts: Counter = field(default_factory=Counter)

    def __post_init__(self) -> None:
        self.queues: dict[str, dict[int, Any]] = {n: {} for n in self.names}
        self.latest: dict[str, int] = {}
        self.first: dict[str, int] = {}
        self.latest_stamp: dict[str, int] = {}
        self.ready: dict[int, SyncedSet] = {}
        self.last_emitted: int | None = None
        self.last_jump_ns = 0  # how far back the last clock jump went
        if self.min_streams is None:
            self.min_streams = len(self.names)
        if not 1 <= self.min_streams <= len(self.names):
            raise ValueError(f"min_streams must be in 1..{len(self.names)}")

    def live(self, now_ns: int) -> list[str]:
        """Streams that are not stalled. One that never delivered counts as live for the first
        stall_timeout after the first message of any stream."""
        if self.min_streams == len(self.names) or not self.latest:
            return list(self.names)
        first = min(self.first.values())
        return [n for n in self.names
                if (now_ns - self.latest[n] <= self.stall_timeout_ns if n in self.latest
                    else now_ns - first <= self.stall_timeout_ns)]

    def reset(self) -> None:
        """Forget every queued message, held set and stamp (arrival times, i.e. which streams are
        live, are kept)."""
        for q in self.queues.values():
            self.counts["dropped"] += len(q)
            q.clear()
        self.ready.clear()
        self.latest_stamp.clear()
        self.last_emitted = None

    def add(self, name: str, stamp_ns: int, msg: Any, now_ns: int | None = None) -> SyncedSet | None:
        """Add one message (arrival time now_ns, default its stamp); returns the set it completes."""
        if name not in self.queues:
            raise KeyError(name)
        now = stamp_ns if now_ns is None else now_ns
        newest = self.latest_stamp.get(name)
        if newest is not None and stamp_ns < newest - self.clock_jump_ns:
            self.counts["clock_jumps"] += 1
            self.last_jump_ns = newest - stamp_ns
            self.reset()
        # even a stale message shows that its stream is alive
        self.latest[name] = max(now, self.latest.get(name, now))
        self.first.setdefault(name, now)
        self.latest_stamp[name] = max(stamp_ns, self.latest_stamp.get(name, stamp_ns))
        if self.last_emitted is not None and stamp_ns <= self.last_emitted:
            self.counts["stale"] += 1
            return self._release(now) if self.ordered else None
        q = self.queues[name]
        if stamp_ns in q:
            self.counts["duplicate"] += 1
        q[stamp_ns] = msg
        while len(q) > self.queue_size:
            del q[min(q)]
            self.counts["dropped"] += 1
        live = self.live(now)
        done = self._match(name, stamp_ns, live)
        if not self.ordered:
            return done
        if done is not None:
            self.ready[done.stamp_ns] = done
        return self._release(now)

    def _release(self, now: int) -> SyncedSet | None:
        """ordered mode: the oldest held set, once no older queued message can complete."""
        live = self.live(now)
        if len(live) < len(self.names):
            # a stream has stalled: messages queued while waiting for it can now form partial sets
            for a in live:
                for s in sorted(self.queues[a]):
                    if s in self.queues[a] and (not self.ready or s < min(self.ready)):
                        done = self._match(a, s, live)
                        if done is not None:
                            self.ready[done.stamp_ns] = done
        if not self.ready:
            return None
        oldest = min(self.ready)
        for a in live:
            for s in self.queues[a]:
                if s >= oldest:
                    continue
                # could the set of this older message still complete?
                if all(any(abs(t - s) < self.slop_ns for t in self.queues[b]) or
                       self.latest_stamp.get(b, -1) < s + self.slop_ns for b in live if b != a):
                    return None  # wait for it
        for n in self.names:
            for s in [s for s in self.queues[n] if s < oldest]:
                del self.queues[n][s]
                self.counts["dropped"] += 1
        out = self.ready.pop(oldest)
        self.last_emitted = max(self.last_emitted or oldest, oldest)
        return out

    def _match(self, name: str, stamp_ns: int, live: list[str]) -> SyncedSet | None:
        if name not in live or len(live) < self.min_streams:
            return None
        others = [n for n in live if n != name]
        candidates = []
        for n in others:
            near = sorted((abs(s - stamp_ns), s) for s in self.queues[n] if abs(s - stamp_ns) <= self.slop_ns)
            if not near:
                return None
            candidates.append([s for _, s in near])
        for combo in itertools.product(*candidates):
            stamps = dict(zip(others, combo, strict=True))
            stamps[name] = stamp_ns
            if max(stamps.values()) - min(stamps.values()) < self.slop_ns or len(stamps) == 1:
                msgs = {n: self.queues[n].pop(stamps[n]) for n in live}
                newest = max(stamps.values())
                if not self.ordered:
                    self.last_emitted = newest
                    # anything at or before the emitted set can no longer be used
                    for n in self.names:
                        for s in [s for s in self.queues[n] if s <= newest]:
                            del self.queues[n][s]
                            self.counts["dropped"] += 1
                if len(live) < len(self.names):
                    self.counts["partial_sets"] += 1
                self.counts["sets"] += 1
                return SyncedSet(newest, {n: msgs[n] for n in self.names if n in msgs},
                                 {n: stamps[n] for n in self.names if n in stamps})
        return None
