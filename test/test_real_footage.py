"""Real footage. Compressed camera images (issue 17, item 1): sensor_msgs/CompressedImage as
image_transport's compressed plugin records it, decoded by the segmentation node; `process` takes a
bag that holds only `<camera>/image_raw/compressed`. A real recording (issue 29, bags/
pose2sim_balancing: four portrait cameras, a Pose2Sim calibration, a TRC reference) through the
public path: rig import, from-videos, process with the shipped real_footage.yaml, eval --reference."""

from __future__ import annotations

import numpy as np
import pytest
from test_segmentation_node import _frame

from graph_helpers import PAPER_YAML, ROOT, executable, next_domain_id
from voxpose_common.image_conversions import (
    ImageFormatError,
    array_to_compressed,
    compressed_to_array,
)

BAG = ROOT / "bags" / "slow"


class _Msg:
    format = ""
    data = b""


def test_png_round_trips_exactly_and_jpeg_closely() -> None:
    rng = np.random.default_rng(1)
    rgb = rng.integers(0, 256, (24, 32, 3), dtype=np.uint8)
    rgb[:, :16] = (200, 30, 10)  # a flat red half: JPEG keeps its colour (channel order checked)
    m = array_to_compressed(_Msg(), rgb, "png")
    assert m.format == "rgb8; png compressed bgr8"
    assert np.array_equal(compressed_to_array(m), rgb)
    m = array_to_compressed(_Msg(), rgb, "jpeg", 95)
    back = compressed_to_array(m)
    assert back.shape == rgb.shape and np.abs(back[4:20, 2:12].astype(int) - (200, 30, 10)).max() < 12
    mono = rng.integers(0, 256, (8, 8), dtype=np.uint8)
    m = array_to_compressed(_Msg(), mono, "png")
    assert m.format == "mono8; png compressed mono8" and np.array_equal(compressed_to_array(m), mono)


def test_undecodable_compressed_images_are_one_line() -> None:
    m = _Msg()
    m.format, m.data = "rgb8; jpeg compressed bgr8", b"\xff\xd8 not a jpeg"
    with pytest.raises(ImageFormatError, match=r"does not decode"):
        compressed_to_array(m)
    m.format = "theora"
    with pytest.raises(ImageFormatError, match=r"unsupported compressed format 'theora'"):
        compressed_to_array(m)
    m.format, m.data = "jpeg", b""
    with pytest.raises(ImageFormatError, match="empty"):
        compressed_to_array(m)


def _compressed_segmentation(domain_id, probe, start_node, *params: str):
    """A segmentation node on /cam0's compressed images (lossless QoS, `params` as -p name:=value),
    the list its silhouettes arrive in, and a publisher of its input, matched."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import CompressedImage, Image

    args = [executable("voxpose_segmentation", "segmentation_node"), "--ros-args", "-r", "__ns:=/cam0",
            "-p", "lossless:=true", "-p", "image_transport:=compressed"]
    for p in params:
        args += ["-p", p]
    node = start_node(args, domain_id, "seg")
    got: list = []
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    probe.node.create_subscription(Image, "/cam0/silhouette", got.append, qos)
    pub = probe.node.create_publisher(CompressedImage, "/cam0/image_raw/compressed", qos)
    assert probe.spin_until(lambda: pub.get_subscription_count() > 0, 20), node.output()
    return node, got, pub


@pytest.mark.slow
def test_segmentation_node_on_compressed_input(domain_id, probe, start_node) -> None:
    """image_transport:=compressed: a frame that does not decode is dropped, counted and logged;
    PNG frames give the silhouettes raw frames give."""
    from sensor_msgs.msg import CompressedImage

    node, got, pub = _compressed_segmentation(domain_id, probe, start_node)
    rng = np.random.default_rng(0)

    bad = CompressedImage(format="rgb8; jpeg compressed bgr8", data=b"\x00\x01\x02")
    pub.publish(bad)
    for k in range(25):
        m = array_to_compressed(CompressedImage(), _frame(rng, k >= 20), "png")
        m.header.stamp.sec = k
        pub.publish(m)
        probe.spin_until(lambda: False, 0.02)
    assert probe.spin_until(lambda: len(got) >= 5, 15), node.output()
    assert [m.header.stamp.sec for m in got] == [20, 21, 22, 23, 24]
    sil = np.frombuffer(bytes(got[-1].data), np.uint8).reshape(48, 64)
    assert sil[25, 28] == 255 and sil[2, 2] == 0
    assert "bad_compressed_image, 1 so far" in node.output() and "does not decode" in node.output()
    assert node.proc.poll() is None


@pytest.mark.slow
def test_segmentation_node_takes_the_settings_for_jpeg_input(domain_id, probe, start_node) -> None:
    """lossy_input auto: JPEG frames get the background model's settings for compressed input,
    except a parameter set by hand (sigma_floor here), and the silhouettes are the core's with
    those settings on the same decoded frames."""
    from sensor_msgs.msg import CompressedImage

    from voxpose_segmentation import (
        CleanupParams,
        HorprasertModel,
        HorprasertParams,
        clean_silhouette,
        for_lossy_input,
    )

    node, got, pub = _compressed_segmentation(domain_id, probe, start_node, "sigma_floor:=2.5")
    rng = np.random.default_rng(0)
    sent = []
    for k in range(25):
        m = array_to_compressed(CompressedImage(), _frame(rng, k >= 20), "jpeg", 90)
        m.header.stamp.sec = k
        sent.append(compressed_to_array(m))
        pub.publish(m)
        probe.spin_until(lambda: False, 0.02)
    assert probe.spin_until(lambda: len(got) >= 5, 15), node.output()
    params = for_lossy_input(HorprasertParams(sigma_floor=2.5))
    assert params.sigma_floor == 2.5 and params.chroma_bleed_px > 0
    model = HorprasertModel(params)
    model.train(np.stack(sent[:20]))
    for msg, img in zip(got, sent[20:], strict=True):
        expected = clean_silhouette(model.foreground(img), CleanupParams())
        assert np.array_equal(np.frombuffer(bytes(msg.data), np.uint8).reshape(48, 64), expected)
    assert "lossy input (JPEG frames): the settings for compressed input" in node.output()
    assert "chroma_bleed_px 4" in node.output() and "sigma_floor" not in node.output()


def _compress_and_process(tmp_path, codec: str, *options: str) -> dict:
    """`voxpose bag compress` of the committed `slow` into tmp_path/<codec>, `process` on that at
    rate 2 into tmp_path/out (logs in out_logs), the paper's pipeline (compressed input is the
    background model's concern); the evaluation of its poses."""
    import subprocess

    from voxpose_common.dds import ros_env
    from voxpose_eval.evaluate import evaluate

    env = ros_env(next_domain_id())
    wrapper = str(ROOT / "ros2_ws" / "voxpose")
    bag = tmp_path / codec
    r = subprocess.run([wrapper, "bag", "compress", "--bag", str(BAG), "--codec", codec, *options, "--out", str(bag)],
                       capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    r = subprocess.run([wrapper, "process", "--bag", str(bag), "--rig", str(bag / "rig.yaml"), "--out",
                        str(tmp_path / "out"), "--rate", "2", "--params", str(PAPER_YAML)], capture_output=True,
                       text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    return evaluate(tmp_path / "out", bag)


@pytest.mark.slow
def test_process_on_a_png_compressed_bag_gives_the_raw_bags_poses(tmp_path) -> None:
    """`voxpose bag compress --codec png` then `process`: segmentation decodes what was recorded,
    so the poses are the raw bag's (lossless), through the whole graph."""
    from voxpose_bench.tracker import carved_frames, tracking_stats
    from voxpose_common.bag_io import open_reader

    got = _compress_and_process(tmp_path, "png")
    with open_reader(tmp_path / "png") as reader:
        topics = {c.topic for c in reader.connections}
    assert "/cam0/image_raw/compressed" in topics and "/cam0/image_raw" not in topics
    assert got["pose_messages"] == 40
    alone = tracking_stats(carved_frames(BAG, silhouettes="computed"))
    assert abs(alone["mpjpe_mm"] - got["mpjpe_mm"]) < 0.5, (alone["mpjpe_mm"], got["mpjpe_mm"])
    assert "[decode cam0] timing: 60 frames" in (tmp_path / "out_logs" / "cam0_segmentation.log").read_text()


@pytest.mark.slow
def test_process_on_a_jpeg_compressed_bag_tracks(tmp_path) -> None:
    """`voxpose bag compress --codec jpeg --quality 90` then `process`: every segmentation node
    takes the settings for compressed input by itself, and the graph's poses are those of the
    same stages run offline on the same JPEG frames (bench.tracker's "jpeg" silhouettes). Measured:
    128 mm swap-tolerant MPJPE, head located 95 % (raw frames: 36 mm; before the settings were
    automatic and had chroma_bleed_px: 587 mm, head located 0 %)."""
    from voxpose_bench.tracker import carved_frames, tracking_stats

    got = _compress_and_process(tmp_path, "jpeg", "--quality", "90")
    assert got["pose_messages"] == 40
    assert got["mpjpe_swap_tolerant_mm"] < 160 and got["head_located_percent"] >= 90, got
    alone = tracking_stats(carved_frames(BAG, silhouettes="jpeg"))
    assert abs(alone["mpjpe_mm"] - got["mpjpe_mm"]) < 0.5, (alone["mpjpe_mm"], got["mpjpe_mm"])
    for k in range(4):
        assert "lossy input (JPEG frames)" in (tmp_path / "out_logs" / f"cam{k}_segmentation.log").read_text()


@pytest.mark.slow
def test_process_with_the_learned_segmentation(tmp_path) -> None:
    """`method: learned` for every segmentation node (no empty frames used): the graph tracks the
    committed `slow` recording, less well than with the background model (measured: 125 mm
    against 36, head located 100 %, silhouette F1 0.74-0.85, shadows partly taken for the person)."""
    import subprocess

    from voxpose_common.dds import ros_env
    from voxpose_eval.evaluate import evaluate

    params = tmp_path / "learned.yaml"
    params.write_text("/**/segmentation:\n  ros__parameters:\n    method: learned\n"
                      "/tracker:\n  ros__parameters:\n    method: ekf\n")  # (the selfie model gives no keypoints)
    r = subprocess.run([str(ROOT / "ros2_ws" / "voxpose"), "process", "--bag", str(BAG), "--rig", str(BAG / "rig.yaml"),
                        "--out", str(tmp_path / "out"), "--rate", "1", "--params", str(params)],
                       capture_output=True, text=True, env=ros_env(next_domain_id()), timeout=300)
    assert r.returncode == 0, r.stderr
    got = evaluate(tmp_path / "out", BAG)
    assert got["mpjpe_mm"] < 180 and got["head_located_percent"] >= 90, got
    assert all(got["silhouettes"][f"cam{k}"]["f1"] > 0.65 for k in range(4)), got["silhouettes"]


REAL = ROOT / "bags" / "pose2sim_balancing"
REAL_FRAMES = 30


@pytest.mark.slow
def test_a_real_recording_through_the_public_path(tmp_path) -> None:
    """The first 30 frames of the Pose2Sim recording: `rig import --format toml`, `bag from-videos`
    (cam01/cam02's 1080-wide videos padded to the calibration's 1088, with a warning), `process
    --params ros2_ws/config/real_footage.yaml` (segmentation `method: person`, tracker `method:
    fit` on the hull, the silhouettes and the keypoints), `eval --reference` on the 12 limb joints.
    Measured: 43.5 mm swap-tolerant and strict on these 30 frames (40.8 on all 100; the hull and
    silhouettes alone gave 169 / 275 mm); every frame set a pose."""
    import json
    import subprocess

    from voxpose_common.dds import ros_env

    env = ros_env(next_domain_id())
    wrapper = str(ROOT / "ros2_ws" / "voxpose")

    def voxpose(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
        r = subprocess.run([wrapper, *args], capture_output=True, text=True, env=env, timeout=timeout)
        assert r.returncode == 0, r.stderr[-3000:]
        return r

    rig, bag, out = tmp_path / "rig.yaml", tmp_path / "bag", tmp_path / "out"
    voxpose("rig", "import", "--format", "toml", str(REAL / "Calib_qualisys.toml"), "--out", str(rig))
    r = voxpose("bag", "from-videos", "--rig", str(rig), *(str(REAL / f"cam0{k}.mp4") for k in range(1, 5)),
                "--frames", str(REAL_FRAMES), "--out", str(bag))
    assert f"wrote {REAL_FRAMES} frame sets of 4 cameras" in r.stdout
    padded = [ln for ln in r.stderr.splitlines() if "taken as the codec's padding" in ln]
    assert [ln.split(": ")[2] for ln in padded] == ["cam_01", "cam_02"], r.stderr
    r = voxpose("process", "--bag", str(bag), "--rig", str(rig), "--out", str(out), "--params",
                str(ROOT / "ros2_ws" / "config" / "real_footage.yaml"), "--rate", "0", timeout=1800)
    assert f"voxpose process: {REAL_FRAMES} poses for {REAL_FRAMES} frame sets\n" in r.stderr, r.stderr[-3000:]
    assert "warning" not in r.stderr, r.stderr[-3000:]
    counts = {ln.split()[0]: int(ln.split()[1]) for ln in r.stdout.splitlines()[1:] if ln.strip().startswith("/")}
    assert counts["/voxpose/body_pose"] == REAL_FRAMES
    assert all(counts[f"/cam_0{k}/{t}"] == REAL_FRAMES for k in range(1, 5) for t in ("silhouette", "keypoints"))
    r = voxpose("eval", "--pred", str(out), "--reference", str(REAL / "reference_filt_butterworth.trc"),
                "--reference-axes", "zxy", "--bag", str(bag))
    result = json.loads((tmp_path / "out_eval.json").read_text())
    assert result["frames"] == REAL_FRAMES and result["lost_frames"] == 0, result["frames"]
    # measured 43.5 / 43.5 mm; left and right from the keypoints: strict within 5 mm of tolerant
    assert result["mpjpe_swap_tolerant_mm"] < 55.0 and result["mpjpe_mm"] < result["mpjpe_swap_tolerant_mm"] + 5.0, (
        result["mpjpe_swap_tolerant_mm"], result["mpjpe_mm"])
    assert set(result["per_joint_swap_tolerant_mm"]) == {
        f"{j}_{s}" for j in ("shoulder", "elbow", "wrist", "hip", "knee", "ankle") for s in ("left", "right")}
