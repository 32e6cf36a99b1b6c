"""Hostile input to carving and the tracker, in process (issue 32): property-based, malformed
messages for every subscription of the two nodes (silhouettes raw and compressed, extrinsics,
camera_info; voxel grids; the fit's silhouettes), fed to the nodes' callbacks between valid frames
of the `slow` recording: the node stays up, each one is a counted drop, memory stays bounded, and
the valid frames give exactly what they give without them. Over DDS: test_hostile_graph.py."""

from __future__ import annotations

import copy
import math
import struct
import tracemalloc
import zlib
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from graph_helpers import ROOT

BAG = ROOT / "bags" / "slow"
RIG = BAG / "rig.yaml"
W, H = 320, 240
PROPERTY = settings(max_examples=40, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
any_float = st.floats(allow_nan=True, allow_infinity=True)
absurd = st.one_of(st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e30]),
                   st.floats(1001.0, 1e308), st.floats(-1e308, -1001.0))


@pytest.fixture(scope="module")
def recording() -> tuple[list[int], dict[int, dict[str, np.ndarray]]]:
    """Six frame sets of `slow` with the person in view: stamps and true silhouettes per camera."""
    from voxpose_common.bag_io import read_topics
    from voxpose_common.image_conversions import image_to_array

    raw = read_topics(BAG, lambda t: t.endswith("/silhouette_truth"))
    stamps = sorted(raw["/cam0/silhouette_truth"])[24:30]
    return stamps, {t: {f"cam{k}": image_to_array(raw[f"/cam{k}/silhouette_truth"][t], ("mono8",)) for k in range(4)}
                    for t in stamps}


@contextmanager
def in_process(node_cls, domain_id: int, unsubscribed: tuple[str, ...] = (), **params) -> Iterator:
    """The node in this process (its callbacks called directly), with what it publishes kept in
    node.published[topic]; every topic but those in `unsubscribed` has a subscriber (a node builds
    some outputs only while somebody subscribes)."""
    import rclpy

    args = ["t", "--ros-args"] + [a for k, v in params.items() for a in ("-p", f"{k}:={v}")]
    rclpy.init(args=args, domain_id=domain_id)
    try:
        node = node_cls()
        node.published = {}
        for pub in node.publishers:
            topic = pub.topic_name.lstrip("/")
            node.published[topic] = out = []
            pub.publish = out.append
            pub.get_subscription_count = (lambda n=int(topic not in unsubscribed): n)
        try:
            yield node
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown()


def silhouette_msg(sil: np.ndarray, stamp: int, transport: str):
    from sensor_msgs.msg import CompressedImage, Image

    from voxpose_common.image_conversions import fill_image, silhouette_to_compressed
    from voxpose_common.stamps import set_stamp

    msg = silhouette_to_compressed(CompressedImage(), sil) if transport == "compressed" else fill_image(Image(), sil, "mono8")
    set_stamp(msg.header.stamp, stamp)
    return msg


def carved_grids(stamps: list[int], sils: dict[int, dict[str, np.ndarray]], domain_id: int) -> list:
    """The VoxelGrid messages a CarvingNode in this process publishes for these frame sets."""
    from voxpose_carving.node import CarvingNode

    with in_process(CarvingNode, domain_id, rig_file=RIG) as carving:
        for t in stamps:
            for cam, s in sils[t].items():
                carving.on_silhouette(cam, silhouette_msg(s, t, "raw"))
        return list(carving.published["voxpose/voxels"])


def png_claiming(width: int, height: int) -> bytes:
    """The issue's 69-byte PNG: an IHDR of width x height, four zero bytes of data."""
    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)) \
        + chunk(b"IDAT", zlib.compress(bytes(4))) + chunk(b"IEND", b"")


@st.composite
def bad_silhouettes(draw, transport: str):
    """A silhouette message no camera of the rig can have: raw with another encoding, size, a short
    step or the wrong amount of data; compressed garbage, the 69-byte PNG, a PNG of another size,
    truncated or in colour, a JPEG claiming 65500x65500."""
    from sensor_msgs.msg import CompressedImage, Image

    from voxpose_common.image_conversions import array_to_compressed, fill_image, silhouette_to_compressed

    sil = np.zeros((H, W), np.uint8)
    sil[60:200, 100:220] = 255
    if transport == "raw":
        msg = fill_image(Image(), sil, "mono8")
        kind = draw(st.sampled_from(["encoding", "width", "height", "step", "data"]))
        if kind == "encoding":
            msg.encoding = draw(st.sampled_from(["rgb8", "bgr8", "mono16", "8UC1", "", "yuv422"]))
        elif kind in ("width", "height"):
            setattr(msg, kind, draw(st.integers(0, 2**32 - 1).filter(lambda v: v != (W if kind == "width" else H))))
        elif kind == "step":
            msg.step = draw(st.integers(0, W - 1))
        else:
            n = draw(st.integers(0, 2 * W * H).filter(lambda v: v != W * H))
            msg.data = (bytes(sil.tobytes()) * 2)[:n]
        return msg
    kind = draw(st.sampled_from(["garbage", "bomb", "jpeg bomb", "size", "truncated", "colour"]))
    msg = silhouette_to_compressed(CompressedImage(), sil)
    if kind == "garbage":
        msg.data = draw(st.sampled_from([b"", b"\x89PNG\r\n\x1a\n", b"\xff\xd8"])) + draw(st.binary(max_size=200))
    elif kind == "bomb":
        msg.data = png_claiming(100000, 100000)
    elif kind == "jpeg bomb":
        data = bytearray(array_to_compressed(CompressedImage(), sil, "jpeg").data)
        i = data.find(b"\xff\xc0")
        data[i + 5:i + 9] = struct.pack(">HH", 65500, 65500)
        msg.data = bytes(data)
    elif kind == "size":
        msg = silhouette_to_compressed(CompressedImage(), sil[: draw(st.integers(1, H - 1))])
    elif kind == "truncated":
        msg.data = bytes(msg.data)[: draw(st.integers(0, len(msg.data) - 1))]
    else:
        msg = array_to_compressed(CompressedImage(), np.dstack([sil, sil, sil]), "png")
    return msg


@st.composite
def bad_extrinsics(draw):
    """A world -> camera transform with a NaN, infinite or absurd translation, or no rotation."""
    from geometry_msgs.msg import TransformStamped

    msg = TransformStamped()
    msg.transform.rotation.w = 1.0
    msg.transform.translation.z = 3.9
    if draw(st.booleans()):
        setattr(msg.transform.translation, draw(st.sampled_from("xyz")), draw(absurd))
    else:
        q = msg.transform.rotation
        q.x, q.y, q.z, q.w = draw(st.sampled_from([(0.0, 0.0, 0.0, 0.0), (math.nan, 0.0, 0.0, 1.0),
                                                   (0.0, math.inf, 0.0, 1.0)]))
    return msg


@st.composite
def bad_camera_infos(draw):
    """A CameraInfo that is no camera of the rig: K or D not finite, no focal length, K's last row
    wrong, another size or distortion model."""
    from sensor_msgs.msg import CameraInfo

    from voxpose_common.rig import load_rig

    f = load_rig(RIG).cameras[0].camera_info_fields()
    msg = CameraInfo(width=W, height=H, distortion_model="plumb_bob", k=list(f["k"]), d=list(f["d"]))
    kind = draw(st.sampled_from(["k", "focal", "row", "d", "size", "model"]))
    k = list(msg.k)
    if kind == "k":
        k[draw(st.integers(0, 8))] = draw(st.sampled_from([math.nan, math.inf, -math.inf]))
    elif kind == "focal":
        k[draw(st.sampled_from([0, 4]))] = draw(st.one_of(st.floats(-1e9, 0.0), st.floats(1.1e6, 1e300)))
    elif kind == "row":
        k[8] = draw(any_float.filter(lambda v: v != 1.0))
    elif kind == "d":
        msg.d = [draw(st.one_of(absurd, st.floats(101.0, 1e300)))] + [0.0] * 4
    elif kind == "size":
        msg.width = draw(st.integers(0, 2**32 - 1).filter(lambda v: v != W))
    else:
        msg.distortion_model = draw(st.sampled_from(["equidistant", "rational_polynomial", "fisheye"]))
    msg.k = k
    return msg


def grids_of(node) -> list[tuple[bytes, tuple]]:
    return [(bytes(g.occupancy), (g.size_x, g.size_y, g.size_z, g.origin.x, g.origin.y, g.origin.z))
            for g in node.published["voxpose/voxels"]]


@pytest.mark.slow
@pytest.mark.parametrize("transport", ["raw", "compressed"])
def test_carving_drops_every_malformed_input_and_carves_as_before(transport, recording, domain_id) -> None:
    from voxpose_carving.node import CarvingNode

    stamps, sils = recording
    with in_process(CarvingNode, domain_id, rig_file=RIG, silhouette_transport=transport,
                    use_camera_info="true") as node:
        for t in stamps:  # the reference: every set once, clean
            for cam, s in sils[t].items():
                node.on_silhouette(cam, silhouette_msg(s, t, transport))
        reference = grids_of(node)
        assert len(reference) == len(stamps) and node.drops.total() == 0
        hostile = st.lists(st.one_of(st.tuples(st.just("silhouette"), bad_silhouettes(transport)),
                                     st.tuples(st.just("extrinsics"), bad_extrinsics()),
                                     st.tuples(st.just("camera_info"), bad_camera_infos())), min_size=1, max_size=8)
        rounds = [0]

        @PROPERTY
        @given(hostile, st.lists(st.sampled_from(["cam0", "cam1", "cam2", "cam3"]), min_size=8, max_size=8),
               st.integers(2, len(stamps) - 1))
        def run(messages, cameras, at) -> None:
            rounds[0] += 1
            offset = rounds[0] * 10**10  # later stamps each round: no set is stale
            before, published = node.drops.total(), len(node.published["voxpose/voxels"])
            for i, t in enumerate(stamps[:2] + stamps[at:at + 1]):
                if i == 2:  # the hostile messages amid a set
                    tracemalloc.start()
                    for (what, msg), cam in zip(messages, cameras, strict=False):
                        getattr(node, f"on_{what}")(cam, msg)
                    peak = tracemalloc.get_traced_memory()[1]
                    tracemalloc.stop()
                    assert peak < 30e6, peak  # nothing is decoded or unpacked at its claimed size
                for cam, s in sils[t].items():
                    node.on_silhouette(cam, silhouette_msg(s, t + offset, transport))
            assert node.drops.total() - before == len(messages), dict(node.drops.counts)
            got = grids_of(node)[published:]
            assert got == reference[:2] + reference[at:at + 1]

        run()
        counts = node.drops.counts
        assert counts["bad_extrinsics"] and counts["bad_camera_info"]
        assert counts["bad_silhouette"] + counts["wrong_size"] + counts["too_large"] > 0


def test_carving_keeps_its_extrinsics_against_the_issues_translations(recording, domain_id) -> None:
    """NaN, infinite, 1e300 and 2 km translations: each a counted drop naming the camera, and the
    camera carves where it did."""
    from geometry_msgs.msg import TransformStamped

    from voxpose_carving.node import CarvingNode

    stamps, sils = recording
    with in_process(CarvingNode, domain_id, rig_file=RIG) as node:
        cam = node.carver.cameras["cam1"]
        R, T = cam.R.copy(), cam.T.copy()
        for value in (math.nan, math.inf, 1e300, 2000.0):
            msg = TransformStamped()
            msg.transform.rotation.w = 1.0
            msg.transform.translation.x = value
            node.on_extrinsics("cam1", msg)
        assert node.drops.counts["bad_extrinsics"] == 4
        np.testing.assert_array_equal(cam.R, R)
        np.testing.assert_array_equal(cam.T, T)
        for t in stamps[:1]:
            for c, s in sils[t].items():
                node.on_silhouette(c, silhouette_msg(s, t, "raw"))
        assert node.published["voxpose/voxels"][0].occupied_count > 500


@st.composite
def bad_grids(draw, valid):
    """A VoxelGrid the tracker must not take for a person: header fields not finite, absurd or
    beyond the studio, data that does not match, 300 or unknown cameras, or a valid header over
    noise (random half-full, checkerboard) or more voxels than a person."""
    msg = copy.deepcopy(valid)
    kind = draw(st.sampled_from(["voxel_size", "origin", "size", "occupancy", "labels", "cameras", "encoding",
                                 "noise", "full"]))
    if kind == "voxel_size":
        msg.voxel_size = draw(st.one_of(absurd, st.floats(-10.0, 0.004), st.floats(0.26, 100.0)))
    elif kind == "origin":
        setattr(msg.origin, draw(st.sampled_from("xyz")), draw(st.one_of(absurd, st.floats(3.0, 1e300))))
    elif kind == "size":
        setattr(msg, draw(st.sampled_from(["size_x", "size_y", "size_z"])), draw(st.integers(200, 2**32 - 1)))
    elif kind == "occupancy":
        msg.occupancy = bytes(msg.occupancy)[: draw(st.integers(0, len(msg.occupancy) - 1))]
    elif kind == "labels":
        msg.labels = draw(st.binary(min_size=1, max_size=50))
    elif kind == "cameras":
        msg.cameras_used = draw(st.sampled_from([[f"c{i}" for i in range(300)], ["cam0", "cam0"], ["cam0", "x"]]))
    elif kind == "encoding":
        msg.encoding = draw(st.integers(1, 255))
    else:
        from voxpose_common.voxel_conversions import pack_occupancy

        shape = (msg.size_x, msg.size_y, msg.size_z)
        rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
        if kind == "full":  # the studio's whole volume occupied: 27 m^3
            shape = (70, 70, 44)
            msg.size_x, msg.size_y, msg.size_z = shape
            msg.origin.x, msg.origin.y, msg.origin.z = -1.75, -1.75, 0.0
        rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
        occ = rng.random(shape) < 0.5 if kind == "noise" else np.ones(shape, bool)
        if kind == "noise" and draw(st.booleans()):
            occ = np.indices(shape).sum(axis=0) % 2 == 0
        msg.occupancy, msg.labels = pack_occupancy(occ), b""
    return msg


@pytest.mark.slow
def test_the_tracker_drops_every_malformed_grid_and_tracks_as_before(recording, domain_id) -> None:
    from voxpose_tracker import make_tracker
    from voxpose_tracker.node import TrackerNode

    stamps, sils = recording
    grids = carved_grids(stamps[:3], sils, domain_id)
    with in_process(TrackerNode, domain_id, rig_file=RIG, method="ekf") as node:
        poses = node.published["voxpose/body_pose"]
        for g in grids:
            node.on_voxels(g)
        reference = [(p.tracking_state, [(q.x, q.y, q.z) for q in p.joint_positions]) for p in poses]
        assert reference[-1][0] == 2 and node.drops.total() == 0
        node.tracker = fresh = make_tracker(node.method)
        for g in grids[:2]:
            node.on_voxels(g)
        primed = copy.deepcopy(fresh)
        rounds = [0]

        @PROPERTY
        @given(st.lists(bad_grids(grids[2]), min_size=1, max_size=6))
        def run(messages) -> None:
            rounds[0] += 1
            node.tracker = copy.deepcopy(primed)
            before, published = node.drops.total(), len(poses)
            tracemalloc.start()
            for m in messages:
                node.on_voxels(m)
            peak = tracemalloc.get_traced_memory()[1]
            tracemalloc.stop()
            assert peak < 60e6, peak
            node.on_voxels(grids[2])
            assert node.drops.total() - before == len(messages), dict(node.drops.counts)
            assert all(p.tracking_state == 3 for p in poses[published:-1])  # implausible ones: LOST
            last = poses[-1]
            assert (last.tracking_state, [(q.x, q.y, q.z) for q in last.joint_positions]) == reference[2]

        run()
        counts = node.drops.counts
        assert counts["grid_beyond_limits"] and counts["bad_grid"] and counts["implausible_grid"], dict(counts)


@pytest.mark.parametrize("transport", ["raw", "compressed"])
def test_the_fits_silhouette_buffer_takes_no_malformed_silhouette(transport, recording, domain_id) -> None:
    from voxpose_tracker.node import TrackerNode

    stamps, sils = recording
    with in_process(TrackerNode, domain_id, rig_file=RIG, method="fit", silhouette_transport=transport) as node:
        for cam, s in sils[stamps[0]].items():
            node.on_silhouette(cam, silhouette_msg(s, stamps[0], transport))
        held = {c: list(q) for c, q in node.views.recent.items()}
        assert sum(map(len, held.values())) == 4

        @PROPERTY
        @given(st.lists(st.tuples(st.sampled_from(["cam0", "cam1", "cam9"]), bad_silhouettes(transport)), max_size=6))
        def run(messages) -> None:
            before = node.drops.total()
            for cam, msg in messages:
                node.on_silhouette(cam, msg)
            assert node.drops.total() - before == len(messages)
            assert {c: list(q) for c, q in node.views.recent.items()} == held

        run()


def test_the_issues_grids_at_the_tracker_node(recording, domain_id) -> None:
    """The issue's cases, each with its exact message: 300 camera names (a uint8 count would wrap to
    44) and 1 m voxels are refused from the header, no BodyPose; with the limits raised, 1 m voxels
    give a LOST pose (numbers not finite), never TRACKING with NaN joints."""
    from voxpose_tracker.node import TrackerNode

    stamps, sils = recording
    grids = carved_grids(stamps[:3], sils, domain_id)
    many, metre = copy.deepcopy(grids[2]), copy.deepcopy(grids[2])
    many.cameras_used = [f"cam{i}" for i in range(300)]
    metre.voxel_size = 1.0
    metre.origin.x = metre.origin.y = -3.0
    with in_process(TrackerNode, domain_id, rig_file=RIG, method="ekf") as node:
        poses = node.published["voxpose/body_pose"]
        for g in grids[:2] + [many, metre]:
            node.on_voxels(g)
        assert len(poses) == 2 and node.drops.counts["grid_beyond_limits"] == 2
    with in_process(TrackerNode, domain_id, rig_file=RIG, method="ekf", **{"grid.max_voxel_size": 2.0, "grid.volume_margin": 100.0,
                                                             "hull.max_volume": 1e9}) as node:
        poses = node.published["voxpose/body_pose"]
        for g in grids[:2] + [metre]:
            node.on_voxels(g)
        assert [p.tracking_state for p in poses] == [1, 2, 3]
        assert not poses[-1].joint_positions and node.drops.counts["non_finite_pose"] == 1
        assert node.tracker.counters["non_finite"] == 1


def test_the_issues_200_cubed_grid_costs_the_tracker_little_without_a_rig(domain_id) -> None:
    """Without rig_file the 1 MB grid of 200^3 voxels all occupied (3.1 s and 1.2 GB before) is
    within the sane maxima: unpacked, found to be no one person (1000 m^3), a LOST pose and an empty
    labelled cloud, in well under a second and 40 MB."""
    import time

    from voxpose_common.voxel_conversions import Grid, grid_to_msg
    from voxpose_msgs.msg import VoxelGrid
    from voxpose_tracker.node import TrackerNode

    msg = grid_to_msg(Grid(np.ones((200, 200, 200), bool), np.array([-5.0, -5.0, 0.0]), 0.05), VoxelGrid())
    assert len(msg.occupancy) == 1_000_000
    with in_process(TrackerNode, domain_id) as node:
        tracemalloc.start()
        t0 = time.perf_counter()
        node.on_voxels(msg)
        seconds = time.perf_counter() - t0
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        pose = node.published["voxpose/body_pose"][-1]
        assert pose.tracking_state == 3 and pose.voxel_count == 8_000_000 and not pose.joint_positions
        assert node.published["voxpose/labelled_voxels"][-1].width == 0
        assert node.drops.counts["implausible_grid"] == 1
        assert seconds < 1.0 and peak < 40e6, (seconds, peak)


@pytest.mark.parametrize("node_name", ["tracker", "carving"])
def test_outputs_nobody_subscribes_to_are_not_built(node_name, recording, domain_id) -> None:
    """The tracker's markers, TF and labelled voxels and carving's points are built and published only
    while somebody subscribes; the pose and the grid always; with subscribers, the same frames give
    all of them."""
    from voxpose_carving.node import CarvingNode
    from voxpose_tracker.node import TrackerNode

    stamps, sils = recording
    extras = {"tracker": ("voxpose/body_markers", "tf", "voxpose/labelled_voxels"),
              "carving": ("voxpose/voxels/points",)}[node_name]
    grids = carved_grids(stamps[:2], sils, domain_id)
    for unsubscribed in (extras, ()):
        cls = TrackerNode if node_name == "tracker" else CarvingNode
        with in_process(cls, domain_id, unsubscribed=unsubscribed, rig_file=RIG) as node:
            for i, t in enumerate(stamps[:2]):
                for cam, s in sils[t].items():  # (the tracker's default, the fit, fits them too)
                    node.on_silhouette(cam, silhouette_msg(s, t, "raw"))
                if node_name == "tracker":
                    node.on_voxels(grids[i])
            main = "voxpose/body_pose" if node_name == "tracker" else "voxpose/voxels"
            assert len(node.published[main]) == 2
            for topic in extras:
                assert len(node.published[topic]) == (0 if unsubscribed else 2), topic
            names = node.breakdown.sections
            assert all((f"publish {'/' if t == 'tf' else ''}{t}" in names) == (not unsubscribed) for t in extras)


def test_the_first_grid_waits_for_every_cameras_keypoints_once_some_send_them(recording, domain_id) -> None:
    """Acquisition from some cameras' keypoints alone can take the wrong sides for good: over the
    first grids, once a camera has sent keypoints, a grid waits for those of every camera it was
    carved from; a recording without keypoints is fitted at once, as before."""
    from voxpose_msgs.msg import Keypoints2D
    from voxpose_tracker.node import TrackerNode

    stamps, sils = recording
    grids = carved_grids(stamps[:2], sils, domain_id)

    def keypoints(t: int) -> Keypoints2D:
        from voxpose_common.stamps import set_stamp

        msg = Keypoints2D(names=["nose"], u=[160.0], v=[60.0], confidence=[0.0], score=1.0, model="test")
        set_stamp(msg.header.stamp, t)
        return msg

    with in_process(TrackerNode, domain_id, rig_file=RIG, silhouette_wait=30.0) as node:
        poses = node.published["voxpose/body_pose"]
        for cam, s in sils[stamps[0]].items():
            node.on_silhouette(cam, silhouette_msg(s, stamps[0], "raw"))
        for cam in ("cam0", "cam1", "cam2"):
            node.on_keypoints(cam, keypoints(stamps[0]))
        node.on_voxels(grids[0])
        assert poses == [] and node.pending is grids[0]  # cam3's keypoints are on their way
        node.on_keypoints("cam3", keypoints(stamps[0]))
        assert len(poses) == 1 and node.pending is None
    with in_process(TrackerNode, domain_id, rig_file=RIG, silhouette_wait=30.0) as node:
        poses = node.published["voxpose/body_pose"]
        for i, t in enumerate(stamps[:2]):
            for cam, s in sils[t].items():
                node.on_silhouette(cam, silhouette_msg(s, t, "raw"))
            node.on_voxels(grids[i])
            assert len(poses) == i + 1  # no camera sends keypoints: nothing to wait for
