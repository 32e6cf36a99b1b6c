"""Synchroniser semantics: slop edges, out-of-order and missing messages, queue bounds, k-of-N."""

from __future__ import annotations

import pytest

from voxpose_carving.sync import ApproximateTimeSync

MS = 1_000_000


def feed(sync, events):
    out = []
    for name, t in events:
        s = sync.add(name, t * MS, f"{name}@{t}")
        if s is not None:
            out.append(s)
    return out


def test_exact_and_within_slop_sets() -> None:
    sync = ApproximateTimeSync(["a", "b", "c"], slop_ns=20 * MS)
    sets = feed(sync, [("a", 0), ("b", 0), ("c", 0), ("a", 66), ("c", 70), ("b", 80)])
    assert [s.stamps for s in sets] == [{"a": 0, "b": 0, "c": 0}, {"a": 66 * MS, "b": 80 * MS, "c": 70 * MS}]
    assert sets[1].stamp_ns == 80 * MS


def test_slop_edge_is_exclusive() -> None:
    sync = ApproximateTimeSync(["a", "b"], slop_ns=20 * MS)
    assert feed(sync, [("a", 0), ("b", 20)]) == []  # span == slop: no set (message_filters: < slop)
    assert len(feed(sync, [("b", 19)])) == 1


def test_nearest_candidate_is_chosen() -> None:
    sync = ApproximateTimeSync(["a", "b"], slop_ns=30 * MS)
    (s,) = feed(sync, [("b", 90), ("b", 100), ("a", 99)])
    assert s.stamps == {"a": 99 * MS, "b": 100 * MS}
    assert sync.counts["dropped"] == 1  # b@90 can no longer be used


def test_out_of_order_and_stale() -> None:
    sync = ApproximateTimeSync(["a", "b"], slop_ns=10 * MS)
    sets = feed(sync, [("a", 100), ("a", 33), ("b", 33), ("b", 100), ("a", 66)])
    # a@33 arrived after a@100 but still pairs with b@33; a@66 then is stale? no: 66 > 33 emitted
    assert [s.stamps["a"] for s in sets] == [33 * MS, 100 * MS]
    assert feed(sync, [("b", 66)]) == [] and sync.counts["stale"] == 2


def test_missing_message_leaves_the_set_incomplete_and_queue_is_bounded() -> None:
    sync = ApproximateTimeSync(["a", "b"], queue_size=3, slop_ns=5 * MS)
    sets = feed(sync, [("a", t) for t in range(0, 500, 100)] + [("b", 400)])
    assert [s.stamps for s in sets] == [{"a": 400 * MS, "b": 400 * MS}]
    assert sync.counts["dropped"] >= 2 and all(len(q) <= 3 for q in sync.queues.values())


def test_k_of_n_when_a_stream_stalls_and_resumes() -> None:
    sync = ApproximateTimeSync(["a", "b", "c"], slop_ns=10 * MS, min_streams=2, stall_timeout_ns=200 * MS)
    ev = []
    for t in range(0, 1000, 50):
        ev += [("a", t), ("b", t)] + ([("c", t)] if t < 300 or t >= 700 else [])
    sets = feed(sync, ev)
    by_t = {s.stamp_ns // MS: s.streams for s in sets}
    assert by_t[250] == ["a", "b", "c"]
    assert by_t[600] == ["a", "b"]  # c stalled for more than 200 ms
    assert by_t[750] == ["a", "b", "c"]  # c back
    assert 300 not in by_t or by_t[300] == ["a", "b", "c"]
    assert sync.counts["partial_sets"] >= 5


def test_a_late_stream_is_not_stalled() -> None:
    """Stream c delivers its silhouettes late (arrival after the others' later frames)."""
    sync = ApproximateTimeSync(["a", "b", "c"], slop_ns=10 * MS, min_streams=2, stall_timeout_ns=200 * MS, queue_size=30)
    sets = []
    for t in range(0, 1000, 50):
        for n in ("a", "b"):
            s = sync.add(n, t * MS, n, now_ns=t * MS)
            sets += [s] if s else []
        s = sync.add("c", t * MS, "c", now_ns=t * MS + 120 * MS)  # 120 ms late, every frame
        sets += [s] if s else []
    assert [s.streams for s in sets] == [["a", "b", "c"]] * 20


def test_all_streams_required_by_default() -> None:
    sync = ApproximateTimeSync(["a", "b"], slop_ns=10 * MS, stall_timeout_ns=100 * MS)
    assert feed(sync, [("a", t) for t in range(0, 1000, 50)]) == []
    with pytest.raises(ValueError):
        ApproximateTimeSync(["a"], min_streams=2)


def test_ordered_mode_loses_nothing_when_streams_lag_each_other() -> None:
    """Stream c runs two frames behind a and b; every set comes out, in stamp order."""
    sync = ApproximateTimeSync(["a", "b", "c"], slop_ns=10 * MS, ordered=True, queue_size=30)
    ev = []
    for t in range(0, 1000, 50):
        ev += [("a", t), ("b", t)]
        if t >= 100:
            ev.append(("c", t - 100))
    ev += [("c", 900), ("c", 950)]
    # b is late on frame 450 only (still in order): frame 450 completes after a and c moved on
    i = ev.index(("b", 450))
    ev[i:i + 1] = []
    ev.insert(ev.index(("c", 450)), ("b", 450))
    sets = feed(sync, ev)
    stamps = [s.stamp_ns // MS for s in sets]
    assert stamps == list(range(0, 1000, 50)) and sync.counts["dropped"] == 0


def test_ordered_mode_gives_up_on_a_frame_that_cannot_complete() -> None:
    sync = ApproximateTimeSync(["a", "b"], slop_ns=10 * MS, ordered=True)
    sets = feed(sync, [("a", 0), ("a", 50), ("b", 50), ("b", 100), ("a", 100)])  # b never sends 0
    assert [s.stamp_ns // MS for s in sets] == [50, 100] and sync.counts["dropped"] == 1


def test_ordered_k_of_n_releases_what_waited_for_a_stream_that_stopped() -> None:
    """Offline, stream c stops: the sets queued while waiting for it come out (partial, in stamp
    order) once it counts as stalled; none is held for ever."""
    sync = ApproximateTimeSync(["a", "b", "c"], slop_ns=10 * MS, min_streams=2, stall_timeout_ns=200 * MS,
                               ordered=True, queue_size=100)
    out = []
    for k in range(20):
        t = k * 66 * MS
        for n in ("a", "b", "c") if k < 5 else ("a", "b"):
            done = sync.add(n, t, f"{n}{k}", now_ns=t)
            while done is not None:
                out.append(done)
                done = sync._release(t)
    assert [s.stamp_ns for s in out] == sorted(s.stamp_ns for s in out)
    assert len(out) >= 19 and all(set(s.messages) == {"a", "b"} for s in out[5:])
    assert not sync.ready or len(sync.ready) <= 1


@pytest.mark.parametrize("ordered", [False, True])
def test_clock_jump_back_resets_and_sets_complete_at_once(ordered) -> None:
    """Every camera's stamps jump back 30 s (a host's clock corrected): the synchroniser resets and
    the very next frame set completes; with the jump taken for lateness (clock_jump longer than
    it) every later message would be stale."""
    period = 67
    before = [(n, 100_000 + i * period) for i in range(10) for n in "abc"]
    after = [(n, 70_000 + i * period) for i in range(10) for n in "abc"]
    for clock_jump_ms, expect in ((1000, 10), (60_000, 0)):
        sync = ApproximateTimeSync(["a", "b", "c"], slop_ns=20 * MS, ordered=ordered, clock_jump_ns=clock_jump_ms * MS)
        first = feed(sync, before)
        later = feed(sync, after)
        assert len(first) >= 9
        assert len(later) >= expect - (1 if ordered else 0) and (len(later) > 0) == (expect > 0)
        assert sync.counts["clock_jumps"] == (1 if expect else 0)
        if expect:
            assert sync.last_jump_ns == (100_000 + 9 * period - 70_000) * MS
            assert [s.stamps["a"] for s in later][:2] == [70_000 * MS, (70_000 + period) * MS]
        else:
            assert sync.counts["stale"] == 30


def test_a_small_step_back_is_stale_not_a_reset() -> None:
    sync = ApproximateTimeSync(["a", "b"], slop_ns=10 * MS, clock_jump_ns=1000 * MS)
    feed(sync, [("a", 5000), ("b", 5000)])
    assert feed(sync, [("a", 4900), ("b", 4900)]) == []
    assert sync.counts["stale"] == 2 and sync.counts["clock_jumps"] == 0
    assert len(feed(sync, [("a", 5067), ("b", 5067)])) == 1


def _offset_run(min_streams: int, offset_ms: int, period_ms: int = 67):
    """Four cameras at 15 Hz for 9 s (stamps with ±2 ms of jitter); cam c's clock is offset_ms off
    from 2 s to 5 s (its host's clock stepped, then corrected). Returns (arrival ms, cameras of
    the set) for every set."""
    import numpy as np

    rng = np.random.default_rng(1)
    sync = ApproximateTimeSync(["a", "b", "c", "d"], slop_ns=20 * MS, min_streams=min_streams,
                               stall_timeout_ns=500 * MS)
    sets = []
    for i in range(int(9000 / period_ms)):
        t = 1000 + i * period_ms
        for n in "abcd":
            stamp = t + (offset_ms if n == "c" and 2000 <= t < 5000 else 0) + rng.uniform(-2, 2)
            done = sync.add(n, int(stamp * MS), n, now_ns=(t + 1) * MS)
            if done is not None:
                sets.append((t, tuple(done.streams)))
    return sets, sync


@pytest.mark.parametrize("offset_ms", [100, -100, 33, 2000, -2000])
def test_a_camera_out_of_step_is_left_out_and_taken_back(offset_ms) -> None:
    """k-of-N: a camera that keeps delivering with stamps 100 ms off (ahead or behind) no longer
    blocks every set: within about two stall timeouts the other three are carved, and once its
    clock agrees again it is back within about the same."""
    sets, _ = _offset_run(3, offset_ms)
    four = [t for t, cams in sets if len(cams) == 4]
    three = [t for t, cams in sets if cams == ("a", "b", "d")]
    assert min(four) < 1100 and any(t < 2000 for t in four)
    assert three and min(three) < 2000 + 1500 and max(three) < 5000 + 1500
    gap_in = min(three) - 2000
    back = min(t for t in four if t >= 5000)
    assert gap_in <= 1500 and back - 5000 <= 1500, (gap_in, back)
    # once left out it stays out until corrected (33 ms is half a period: the nearest stamp flips
    # side from frame to frame, and a signed median would call it in step now and then)
    during = [t for t, _ in sets if min(three) <= t < 5000]
    assert len(during) >= (5000 - min(three)) / 67 - 1, during
    assert max(four) > 8000  # carved from four cameras again until the end


def test_out_of_step_needs_k_of_n_and_offsets_are_measured() -> None:
    """With every camera required the offset camera blocks the sets (nothing is invented), and
    offsets() measures its offset from the stamps."""
    sets, sync = _offset_run(4, 100)
    assert not [t for t, _ in sets if 2100 <= t < 5000]
    assert not sync.out_of_step
    s2 = ApproximateTimeSync(["a", "b"], slop_ns=20 * MS, queue_size=10)
    for i in range(10):
        s2.add("a", (1000 + 67 * i) * MS, "a")
        s2.add("b", (1000 + 67 * i + 30) * MS, "b")
    assert s2.offsets("a") == {"b": 30 * MS} and s2.offsets("b") == {"a": -30 * MS}


def test_offsets_only_from_the_stretch_both_streams_cover() -> None:
    """A stream whose recent stamps run ahead of the reference's window (it stalled, then caught
    up, or the other lagged) is measured on the stamps both windows span: 30 ms, not the distance
    to the end of the reference's window (seen as +0.200 s in a loaded run)."""
    sync = ApproximateTimeSync(["a", "b"], slop_ns=20 * MS, queue_size=30)
    for i in range(30):
        sync.recent["a"].append((1000 + 67 * i) * MS)
        sync.recent["b"].append((1000 + 67 * (i + 20) + 30) * MS)  # 20 frames ahead, +30 ms
    assert sync.offsets("a") == {"b": 30 * MS}
    sync.recent["b"].clear()
    sync.recent["b"].extend((1000 + 67 * (i + 29) + 30) * MS for i in range(30))  # 1 stamp in common
    assert sync.offsets("a") == {}  # too few to say


def test_a_stream_from_another_stretch_is_told_apart_not_left_out() -> None:
    """A stream none of whose recent stamps lies within the reference's (started 4 s late) has no
    offset modulo a period; apart() gives the distance of the medians instead, and nothing for
    streams that overlap."""
    sync = ApproximateTimeSync(["a", "b", "c"], slop_ns=20 * MS, queue_size=10)
    for i in range(10):
        sync.recent["a"].append((5000 + 67 * i) * MS)
        sync.recent["b"].append((5000 + 67 * i + 30) * MS)
        sync.recent["c"].append((1000 + 67 * i) * MS)
    assert sync.offsets("a") == {"b": 30 * MS}
    assert sync.apart("a") == {"c": -4000 * MS}
    assert sync.apart("c") == {"a": 4000 * MS, "b": 4000 * MS + 30 * MS}


@pytest.mark.parametrize("ordered", [True, False])
def test_a_silent_stream_releases_the_waiting_sets_without_a_new_arrival(ordered: bool) -> None:
    """2 of 3: c falls silent after frame 5 while a and b queue frames 6-9 within its stall
    timeout (a paced player then waits for their poses and sends nothing more). add() can form no
    set yet; poll() once c is stalled forms the four partial sets, in stamp order."""
    sync = ApproximateTimeSync(["a", "b", "c"], slop_ns=20 * MS, min_streams=2, stall_timeout_ns=500 * MS,
                               ordered=ordered)
    got = []
    for i in range(10):
        t = (1000 + 67 * i) * MS
        for n in ("a", "b", "c") if i < 6 else ("a", "b"):
            arrival = (1000 + 67 * min(i, 6) + 10 * (i - 6 if i >= 6 else 0)) * MS  # 6-9 in a burst
            done = sync.add(n, t, n, now_ns=arrival)
            if done is not None:
                got.append((done.stamp_ns // MS, tuple(done.streams)))
    assert [s for s, _ in got] == [1000 + 67 * i for i in range(6)]
    assert sync.poll((1000 + 67 * 6 + 200) * MS) == []  # c not yet stalled
    late = sync.poll((1000 + 67 * 6 + 600) * MS)
    assert [(d.stamp_ns // MS, tuple(d.streams)) for d in late] == [(1000 + 67 * i, ("a", "b")) for i in range(6, 10)]
    assert sync.poll((1000 + 67 * 6 + 700) * MS) == []  # each set once


def test_poll_leaves_no_camera_out_when_every_camera_is_required() -> None:
    """N of N: a silent camera's frames are waited for however long the quiet lasts."""
    sync = ApproximateTimeSync(["a", "b"], slop_ns=20 * MS, stall_timeout_ns=500 * MS, ordered=True)
    sync.add("a", 1000 * MS, "a", now_ns=1000 * MS)
    sync.add("b", 1000 * MS, "b", now_ns=1000 * MS)
    sync.add("a", 1067 * MS, "a", now_ns=1067 * MS)
    assert sync.poll(5000 * MS) == [] and sorted(sync.queues["a"]) == [1067 * MS]
