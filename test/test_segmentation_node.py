"""The segmentation node over DDS: bad input is dropped and counted without a crash, valid
frames give silhouettes after training, and ~/retrain learns the background again."""

from __future__ import annotations

import numpy as np
import pytest

from graph_helpers import ROOT, executable
from voxpose_common.image_conversions import fill_image


def _frame(rng, person: bool) -> np.ndarray:
    img = np.clip(np.round(np.array([120, 100, 80]) + rng.normal(0, 2, (48, 64, 3))), 0, 255).astype(np.uint8)
    if person:
        img[10:40, 20:36] = (30, 160, 40)
    return img


@pytest.mark.slow
def test_bad_input_good_frames_and_retrain(domain_id, probe, start_node) -> None:
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Image
    from std_srvs.srv import Trigger

    node = start_node([executable("voxpose_segmentation", "segmentation_node"), "--ros-args", "-r", "__ns:=/cam0",
                       "-p", "lossless:=true"], domain_id, "seg")
    got: list = []
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    probe.node.create_subscription(Image, "/cam0/silhouette", got.append, qos)
    pub = probe.node.create_publisher(Image, "/cam0/image_raw", qos)
    assert probe.spin_until(lambda: pub.get_subscription_count() > 0, 20), node.output()
    rng = np.random.default_rng(0)

    def send(img=None, enc="rgb8", cut=0, step=None, stamp=0):
        m = Image()
        fill_image(m, img if img is not None else _frame(rng, False), "rgb8")
        m.encoding = enc
        if step is not None:
            m.step = step
        if cut:
            m.data = bytes(m.data)[:-cut]
        m.header.stamp.sec = stamp
        pub.publish(m)
        probe.spin_until(lambda: False, 0.02)

    send(enc="rgb16")
    send(cut=100)
    send(step=10)
    for k in range(20):
        send(stamp=k)
    for k in range(5):
        send(_frame(rng, True), stamp=100 + k)
    assert probe.spin_until(lambda: len(got) >= 5, 10), node.output()
    assert [m.header.stamp.sec for m in got] == [100, 101, 102, 103, 104]
    sil = np.frombuffer(bytes(got[-1].data), np.uint8).reshape(48, 64)
    assert sil[25, 28] == 255 and sil[2, 2] == 0 and got[-1].encoding == "mono8"
    log = node.output()
    assert "bad_image" in log and "unsupported encoding" in log
    assert node.proc.poll() is None
    # retrain: the next 20 frames are learned again, with the person in them it becomes background
    cli = probe.node.create_client(Trigger, "/cam0/segmentation/retrain")
    assert cli.wait_for_service(timeout_sec=10)
    fut = cli.call_async(Trigger.Request())
    assert probe.spin_until(fut.done, 10) and fut.result().success
    for k in range(20):
        send(_frame(rng, True), stamp=200 + k)
    send(_frame(rng, True), stamp=300)
    assert probe.spin_until(lambda: got[-1].header.stamp.sec == 300, 10), node.output()
    assert np.frombuffer(bytes(got[-1].data), np.uint8).max() == 0
    assert node.interrupt() == 0


@pytest.mark.slow
def test_frames_during_training_are_kept_and_segmented_in_order(domain_id, probe, start_node) -> None:
    """Learning a 640x480 background takes most of a second; the frames that arrive meanwhile (more
    than the subscription's depth of 10) are segmented once the model is ready, none lost."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Image

    node = start_node([executable("voxpose_segmentation", "segmentation_node"), "--ros-args", "-r", "__ns:=/cam0"],
                      domain_id, "seg")
    got: list = []
    probe.node.create_subscription(Image, "/cam0/silhouette", got.append,
                                   QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    pub = probe.node.create_publisher(Image, "/cam0/image_raw",
                                      QoSProfile(depth=40, reliability=ReliabilityPolicy.BEST_EFFORT))
    assert probe.spin_until(lambda: pub.get_subscription_count() > 0, 20), node.output()
    probe.spin_until(lambda: False, 1.0)  # discovery settles on the node's side
    rng = np.random.default_rng(1)
    base = np.clip(np.round(np.array([120, 100, 80]) + rng.normal(0, 2, (480, 640, 3))), 0, 255).astype(np.uint8)
    person = base.copy()
    person[100:400, 200:360] = (30, 160, 40)
    for k in range(20 + 15):
        m = Image()
        fill_image(m, base if k < 20 else person, "rgb8")
        m.header.stamp.sec = k
        pub.publish(m)
        probe.spin_until(lambda: False, 0.04 if k < 20 else 0.012)
    assert probe.spin_until(lambda: len(got) >= 15, 20), node.output()
    probe.spin_until(lambda: False, 0.5)
    assert [m.header.stamp.sec for m in got] == list(range(20, 35)), node.output()
    assert all(np.frombuffer(bytes(m.data), np.uint8).reshape(480, 640)[250, 280] == 255 for m in got)
    assert node.interrupt() == 0


def _attackers_png() -> bytes:
    """69 bytes: a PNG whose IHDR claims 100000x100000 (cv2.imdecode raises cv2.error on it)."""
    import struct
    import zlib

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    ihdr = struct.pack(">IIBBBBB", 100000, 100000, 8, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(bytes(4))) + chunk(b"IEND", b"")


@pytest.mark.slow
def test_the_attackers_png_is_dropped_and_the_node_segments_on(domain_id, probe, start_node) -> None:
    """image_transport:=compressed: the 69-byte PNG claiming 100000x100000 (which made the node exit
    with cv2.error) during the training and after is a counted drop; the node stays up and segments
    the next valid frames."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import CompressedImage, Image

    from voxpose_common.image_conversions import array_to_compressed

    node = start_node([executable("voxpose_segmentation", "segmentation_node"), "--ros-args", "-r", "__ns:=/cam0",
                       "-p", "lossless:=true", "-p", "image_transport:=compressed"], domain_id, "seg")
    got: list = []
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    probe.node.create_subscription(Image, "/cam0/silhouette", got.append, qos)
    pub = probe.node.create_publisher(CompressedImage, "/cam0/image_raw/compressed", qos)
    assert probe.spin_until(lambda: pub.get_subscription_count() > 0, 20), node.output()
    png = _attackers_png()
    assert len(png) == 69
    rng = np.random.default_rng(0)
    for k in range(25):
        if k in (10, 20):
            pub.publish(CompressedImage(format="rgb8; png compressed bgr8", data=png))
        m = array_to_compressed(CompressedImage(), _frame(rng, k >= 20), "png")
        m.header.stamp.sec = k
        pub.publish(m)
        probe.spin_until(lambda: False, 0.02)
    assert probe.spin_until(lambda: len(got) >= 5, 15), node.output()
    assert [m.header.stamp.sec for m in got] == [20, 21, 22, 23, 24]
    sil = np.frombuffer(bytes(got[-1].data), np.uint8).reshape(48, 64)
    assert sil[25, 28] == 255 and sil[2, 2] == 0
    assert node.proc.poll() is None, node.output()
    assert "dropped input (too_large, 1 so far)" in node.output() and "100000x100000" in node.output()
    assert node.interrupt() == 0


def test_rig_file_gives_the_size_every_frame_must_have(domain_id) -> None:
    """rig_file: a frame that is not the rig camera's size (the namespace's camera) is a counted
    drop before its data is read; without the camera in the rig, any size up to max_image_pixels."""
    import rclpy
    from sensor_msgs.msg import Image

    from voxpose_segmentation.node import SegmentationNode

    rig = ROOT / "bags" / "slow" / "rig.yaml"
    for ns, shape in (("/cam1", (240, 320)), ("/cam9", None)):
        rclpy.init(args=["t", "--ros-args", "-r", f"__ns:={ns}", "-p", f"rig_file:={rig}", "-p",
                         "max_image_pixels:=1000000"], domain_id=domain_id)
        try:
            node = SegmentationNode()
            try:
                assert node.shape == shape
                big = Image(encoding="rgb8", width=4000, height=3000, step=12000)  # no data: never read
                node.on_image(big)
                assert node.drops.counts["wrong_size" if shape else "too_large"] == 1
                node.on_image(fill_image(Image(), np.zeros((240, 320, 3), np.uint8), "rgb8"))
                assert len(node.core.collected) == 1 and node.drops.total() == 1
            finally:
                node.destroy_node()
        finally:
            rclpy.shutdown()


def _real_frames(n: int) -> list[np.ndarray]:
    """The first n frames of the real recording's cam03 (1088x1920, the rig's size), RGB."""
    import cv2

    cap = cv2.VideoCapture(str(ROOT / "bags" / "pose2sim_balancing" / "cam03.mp4"))
    frames = []
    for _ in range(n):
        ok, bgr = cap.read()
        assert ok
        frames.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
    cap.release()
    return frames


@pytest.mark.slow
def test_method_person_publishes_silhouettes_and_keypoints(domain_id, probe, start_node) -> None:
    """method person: from the first frame, each frame's silhouette (the model's mask) and its
    keypoints (33 named landmarks in the image's pixels, the image's header) on `keypoints`; a frame
    without a person: an empty silhouette and empty keypoints, counted; timings of the model's steps
    in the node's summary."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Image

    from voxpose_msgs.msg import Keypoints2D
    from voxpose_segmentation import LANDMARK_NAMES, PersonModel

    node = start_node([executable("voxpose_segmentation", "segmentation_node"), "--ros-args", "-r", "__ns:=/cam03",
                       "-p", "lossless:=true", "-p", "method:=person"], domain_id, "seg")
    sils: list = []
    kps: list = []
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    probe.node.create_subscription(Image, "/cam03/silhouette", sils.append, qos)
    probe.node.create_subscription(Keypoints2D, "/cam03/keypoints", kps.append, qos)
    pub = probe.node.create_publisher(Image, "/cam03/image_raw", qos)
    assert probe.spin_until(lambda: pub.get_subscription_count() > 0, 30), node.output()
    frames = _real_frames(2)
    frames.insert(1, np.zeros_like(frames[0]))  # no person in the second frame
    for k, img in enumerate(frames):
        m = fill_image(Image(), img, "rgb8")
        m.header.stamp.sec, m.header.frame_id = 50 + k, "cam03_optical_frame"
        pub.publish(m)
        probe.spin_until(lambda: False, 0.05)
    assert probe.spin_until(lambda: len(sils) >= 3 and len(kps) >= 3, 30), node.output()
    assert [m.header.stamp.sec for m in sils] == [m.header.stamp.sec for m in kps] == [50, 51, 52]
    assert all(m.header.frame_id == "cam03_optical_frame" for m in kps)
    model = PersonModel()
    refs = [model.process(img, 50.0 + k) for k, img in enumerate(frames)]  # the core alone, the same frames
    for k in (0, 2):
        ref, kp = refs[k], kps[k]
        assert list(kp.names) == list(LANDMARK_NAMES) and kp.model == "blazepose_full" and kp.score > 0.5
        assert np.allclose(kp.u, ref.landmarks[:, 0], atol=0.5) and np.allclose(kp.v, ref.landmarks[:, 1], atol=0.5)
        assert np.allclose(kp.confidence, ref.visibility * ref.presence, atol=1e-4)
        sil = np.frombuffer(bytes(sils[k].data), np.uint8).reshape(1920, 1088)
        assert np.array_equal(sil > 0, ref.silhouette > 0)
    empty = kps[1]
    assert list(empty.names) == [] and len(empty.u) == len(empty.v) == len(empty.confidence) == 0 and empty.score == 0
    assert not np.frombuffer(bytes(sils[1].data), np.uint8).any()
    assert node.interrupt() == 0
    log = node.output()
    assert "no person found: empty silhouettes until one is" in log
    assert "person: 3 frames, 2 with a person, 1 without" in log
    for step in ("detector", "landmarks", "mask"):
        assert f"[person {step} cam03] timing:" in log


def test_method_person_without_its_model_file_is_one_line_at_start(domain_id, start_node, tmp_path) -> None:
    node = start_node([executable("voxpose_segmentation", "segmentation_node"), "--ros-args", "-r", "__ns:=/cam0",
                       "-p", "method:=person", "-p", f"person.landmark_model:={tmp_path / 'gone.tflite'}"],
                      domain_id, "seg")
    assert node.proc.wait(60) == 1
    errors = [ln for ln in node.output().splitlines() if "error" in ln.lower()]
    assert len(errors) == 1 and errors[0].startswith("error: segmentation method person: model file"), node.output()
    assert "gone.tflite not found" in errors[0] and "Traceback" not in node.output()
