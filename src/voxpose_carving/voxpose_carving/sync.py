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
  out-of-order message: stale as before;
- out of step: with k-of-N, a stream that keeps delivering but whose stamps are further than
  `slop` from the others' (its host's clock is off) would block every set. When no set has
  completed for `stall_timeout`, the streams' offsets are estimated (`offsets`: the median, over
  the queued messages, of each one's distance to the nearest stamp of another stream) and those
  out of step with the largest group that agrees are left out like stalled ones (`out_of_step`),
  until their stamps agree again (checked every `stall_timeout` while any is left out).
Stamps and arrival times are integer nanoseconds; arrival defaults to the stamp (for tests).

ordered=True (offline processing): sets are released in stamp order. A completed set is held
while an older queued message could still complete its own set (some live stream has not yet
delivered past it); once every such stream has, the older messages are dropped and the set is
released. Streams are assumed to deliver in stamp order each. Costs up to one frame of latency;
loses nothing when the streams merely lag one another.
"""

from __future__ import annotations

import itertools
from collections import Counter, deque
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
        self.recent: dict[str, deque] = {n: deque(maxlen=self.queue_size) for n in self.names}  # stamps
        self.out_of_step: dict[str, int] = {}  # stream -> its offset from the others (ns) while left out
        self._last_set: int | None = None  # arrival time of the last emitted set
        self._last_check: int | None = None
        if self.min_streams is None:
            self.min_streams = len(self.names)
        self.need: int = self.min_streams  # streams a set needs
        if not 1 <= self.need <= len(self.names):
            raise ValueError(f"min_streams must be in 1..{len(self.names)}")

    def live(self, now_ns: int) -> list[str]:
        """Streams that are not stalled. One that never delivered counts as live for the first
        stall_timeout after the first message of any stream."""
        if self.min_streams == len(self.names) or not self.latest:
            return list(self.names)
        first = min(self.first.values())
        return [n for n in self.names
                if (now_ns - self.latest[n] <= self.stall_timeout_ns if n in self.latest
                    else now_ns - first <= self.stall_timeout_ns) and n not in self.out_of_step]

    def offsets(self, ref: str, names: list[str] | None = None) -> dict[str, int]:
        """Each stream's offset from `ref` (ns): the median, over its recent stamps (the last
        queue_size, stale ones too), of the distance to the nearest recent stamp of ref, with the
        sign most of them have; streams with fewer than 3 left out. Only stamps within the span of
        ref's count: a stream whose recent stamps are from another stretch of time (one that stalled,
        or ran ahead) would otherwise be matched to the end of ref's window, a wrong offset. Stamps
        show an offset only modulo the frame period."""
        import numpy as np

        r = np.array(sorted(self.recent[ref]), dtype=np.int64)
        out: dict[str, int] = {}
        if len(r) < 3:
            return out
        for n in names if names is not None else self.names:
            s = np.array(sorted(self.recent[n]), dtype=np.int64)
            s = s[(s >= r[0]) & (s <= r[-1])]
            if n == ref or len(s) < 3:
                continue
            i = np.clip(np.searchsorted(r, s), 1, len(r) - 1)
            nearest = np.where(np.abs(s - r[i - 1]) <= np.abs(s - r[i]), r[i - 1], r[i])
            d = s - nearest
            # the magnitude from |d| (near half a period the nearest stamp flips side, and a
            # median of the signed values would fall near 0), the sign of the majority
            out[n] = int(np.median(np.abs(d))) * (1 if (d > 0).sum() >= (d < 0).sum() else -1)
        return out

    def apart(self, ref: str, names: list[str] | None = None) -> dict[str, int]:
        """The streams offsets() cannot place, because fewer than 3 of their recent stamps lie
        within ref's: the median of their stamps less the median of ref's (ns), not modulo a period
        (a player that started seconds late, a stream from another stretch of a recording)."""
        import numpy as np

        r = sorted(self.recent[ref])
        out: dict[str, int] = {}
        if len(r) < 3:
            return out
        for n in names if names is not None else self.names:
            s = sorted(self.recent[n])
            if n != ref and len(s) >= 3 and sum(r[0] <= t <= r[-1] for t in s) < 3:
                out[n] = int(np.median(s)) - int(np.median(r))
        return out

    def _check_steps(self, now: int) -> None:
        """k-of-N: leave out the streams whose stamps disagree with the largest agreeing group
        (when no set has completed for stall_timeout), take back those that agree again."""
        if self.min_streams == len(self.names):
            return
        if self._last_check is not None and now - self._last_check < self.stall_timeout_ns:
            return
        stuck = self._last_set is None or now - self._last_set > self.stall_timeout_ns
        if not stuck and not self.out_of_step:
            return
        self._last_check = now
        delivering = [n for n in self.names if n in self.latest and now - self.latest[n] <= self.stall_timeout_ns]
        best: list[str] = []
        offsets: dict[str, int] = {}
        for ref in delivering:
            # a stream seconds apart has no offset modulo a period, yet it is out of step
            off = self.offsets(ref, delivering) | self.apart(ref, delivering)
            group = [ref] + [n for n, o in off.items() if abs(o) < self.slop_ns]
            if len(group) > len(best):
                best, offsets = group, off
        if len(best) < self.need:
            return
        # a stream whose offset is unknown (too few stamps) keeps its state
        self.out_of_step = {n: o for n, o in {**self.out_of_step, **offsets}.items()
                            if n not in best and (n in offsets or n in self.out_of_step)}

    def reset(self) -> None:
        """Forget every queued message, held set and stamp (arrival times, i.e. which streams are
        live, are kept)."""
        for q in self.queues.values():
            self.counts["dropped"] += len(q)
            q.clear()
        self.ready.clear()
        self.latest_stamp.clear()
        for r in self.recent.values():
            r.clear()
        self.out_of_step.clear()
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
        self.recent[name].append(stamp_ns)
        self._check_steps(now)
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

    def poll(self, now_ns: int) -> list[SyncedSet]:
        """The sets that time passing completes. When no message at all has arrived for
        stall_timeout, the streams whose newest stamp lies behind the others' queued ones (a camera
        that stopped while the others' next frames came in) are left out of the queued sets, which
        then complete from the rest (k of N; in stamp order when ordered): a paced player waits for
        these very sets and sends nothing more."""
        out: list[SyncedSet] = []
        if not self.latest or now_ns - max(self.latest.values()) <= self.stall_timeout_ns:
            return out
        queued = [t for q in self.queues.values() for t in q]
        if not queued:
            return out
        newest = max(queued)
        live = [n for n in self.names if n not in self.out_of_step
                and self.latest_stamp.get(n, -1) >= newest - self.slop_ns]
        if len(live) == len(self.names) or len(live) < self.need:
            return out
        if self.ordered:
            while (done := self._release(now_ns, live)) is not None:
                out.append(done)
            return out
        for a in live:
            for stamp in sorted(self.queues[a]):
                if stamp in self.queues[a] and (done := self._match(a, stamp, live)) is not None:
                    out.append(done)
        return sorted(out, key=lambda d: d.stamp_ns)

    def _release(self, now: int, live: list[str] | None = None) -> SyncedSet | None:
        """ordered mode: the oldest held set, once no older queued message can complete (`live`:
        the streams that count, default those not stalled)."""
        live = self.live(now) if live is None else live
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
        if name not in live or len(live) < self.need:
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
                self._last_set = self.latest.get(name, stamp_ns)
                return SyncedSet(newest, {n: msgs[n] for n in self.names if n in msgs},
                                 {n: stamps[n] for n in self.names if n in stamps})
        return None
