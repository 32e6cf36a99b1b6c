"""The studio against independent computations: ray-cast silhouettes, joints inside the body,
and a written recording read back by rosbags and by the third-party mcap reader."""

from __future__ import annotations

import numpy as np
import pytest

from voxpose_common.rig import load_rig
from voxpose_sim.body import Subject, capsules, inside_capsules, skeleton
from voxpose_sim.motion import MOTIONS
from voxpose_sim.record import RecordingSpec, body_at, record, spec_from_rig, truth_occupancy
from voxpose_sim.studio import default_rig, make_view, render
from voxpose_sim.truth import parts_truth


def ray_cast_mask(view, caps, near_mask: np.ndarray) -> np.ndarray:
    """Independent reference: a pixel is person when some point of its centre ray lies inside a
    capsule, found by sampling the ray in 2 mm steps. Only pixels of near_mask are tested."""
    v, u = np.nonzero(near_mask)
    o, d = view.model.ray(u.astype(float), v.astype(float))
    dist = np.linalg.norm(np.array([c.a for c in caps] + [c.b for c in caps]) - o, axis=1)
    hit = np.zeros(d.shape[0], bool)
    for s in np.arange(dist.min() - 0.3, dist.max() + 0.3, 0.002):
        todo = np.flatnonzero(~hit)
        hit[todo[inside_capsules(o + s * d[todo], caps) >= 0]] = True
    out = np.zeros(near_mask.shape, bool)
    out[v[hit], u[hit]] = True
    return out


@pytest.mark.slow
@pytest.mark.parametrize(("motion", "camera"), [("slow", 0), ("squat", 1), ("arms", 2)])
def test_rendered_silhouette_matches_ray_sampling(motion, camera) -> None:
    import cv2

    subject = Subject()
    caps = capsules(subject, skeleton(subject, MOTIONS[motion](2.0)))
    view = make_view(default_rig().cameras[camera])
    _, sil, _ = render(view, caps)
    near = cv2.dilate(sil, np.ones((11, 11), np.uint8)) > 0
    exact = ray_cast_mask(view, caps, near)
    iou = np.count_nonzero((sil > 0) & exact) / np.count_nonzero((sil > 0) | exact)
    assert iou > 0.98, iou


def test_ground_truth_joints_are_inside_the_rendered_body() -> None:
    rig = default_rig()
    spec = RecordingSpec("t", motion="arms", frames=5, empty_frames=0)
    fwd, joints, caps = body_at(spec, 3)
    names = [n for n in joints if not n.startswith(("hand_end", "toe", "heel"))]
    pts = np.array([joints[n] for n in names])
    assert np.all(inside_capsules(pts, caps) >= 0)
    for cam in rig.cameras:
        view = make_view(cam)
        _, sil, _ = render(view, caps)
        uv, _ = view.model.project(pts)
        px = np.round(uv).astype(int)
        assert np.all(sil[px[:, 1], px[:, 0]] > 0)
    # the 10-part truth: limbs' z axes point from distal to proximal joint
    parts = parts_truth(joints, fwd)
    c, R, hl, _ = parts["thigh_left"]
    np.testing.assert_allclose(c + R[:, 2] * hl[2], joints["hip_left"], atol=1e-9)


def test_shadow_darkens_without_changing_chromaticity() -> None:
    view = make_view(default_rig().cameras[0])
    subject = Subject()
    caps = capsules(subject, skeleton(subject, MOTIONS["slow"](0.0)))
    img, sil, shadow = render(view, caps)
    assert shadow.sum() > 200
    bg, sh = view.background[shadow], img[shadow].astype(float)
    ratio = sh / bg
    assert np.all(np.abs(ratio - ratio.mean(axis=1, keepdims=True)) < 0.03)  # same factor on R, G, B
    assert 0.5 < ratio.mean() < 0.6


def test_recording_reads_back_with_rosbags_and_mcap(tmp_path) -> None:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from voxpose_common.bag_io import open_reader

    spec = RecordingSpec("tiny", motion="slow", frames=3, empty_frames=2, drop_probability=0.5, jitter_ms=3, seed=7)
    bag = record(spec, tmp_path, progress=False)
    rig = load_rig(bag / "rig.yaml")
    assert spec_from_rig(rig) == spec
    with open_reader(bag) as r:
        counts = {c.topic: c.msgcount for c in r.connections}
        poses = [r.deserialize(raw, c.msgtype) for c, _, raw in r.messages() if c.topic == "/ground_truth/body_pose"]
    assert counts["/ground_truth/body_pose"] == 5
    assert all(2 <= counts[f"/cam{i}/image_raw"] <= 5 for i in range(4))
    assert sum(counts[f"/cam{i}/image_raw"] for i in range(4)) < 20  # frames were dropped
    assert [p.tracking_state for p in poses] == [0, 0, 2, 2, 2]
    assert len(poses[-1].parts) == 10 and len(poses[-1].joint_names) == 14
    with open(next(bag.glob("*.mcap")), "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        msgs = [(ch.topic, m) for _, ch, _, m in reader.iter_decoded_messages(topics=["/cam0/image_raw"])]
    assert len(msgs) == counts["/cam0/image_raw"] and msgs[0][1].width == 320 and msgs[0][1].encoding == "rgb8"


def test_truth_occupancy_at_any_voxel_size() -> None:
    spec = RecordingSpec("t", motion="slow", frames=5, empty_frames=1)
    _, _, caps = body_at(spec, 3)
    stamp = 1_700_000_000_000_000_000 + int(round(3 * 1e9 / spec.rate_hz))
    vols = []
    for vs in (0.05, 0.025):
        shape = tuple(int(round(x / vs)) for x in (1.2, 1.2, 2.0))
        occ = truth_occupancy(spec, stamp, np.array([-0.6, -0.6, 0.0]), shape, vs)
        vols.append(occ.sum() * vs**3)
    # capsule union volume estimated by Monte Carlo as an independent reference
    rng = np.random.default_rng(0)
    pts = rng.uniform([-0.6, -0.6, 0], [0.6, 0.6, 2.0], (400_000, 3))
    ref = np.mean(inside_capsules(pts, caps) >= 0) * 1.2 * 1.2 * 2.0
    assert abs(vols[1] - ref) / ref < 0.05 and abs(vols[0] - ref) / ref < 0.15
