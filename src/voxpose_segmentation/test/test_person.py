"""The BlazePose person model on real footage (bags/pose2sim_balancing: 4 portrait cameras, a
Pose2Sim calibration and reference 3D joints triangulated from these videos by Pose2Sim with
OpenPose): the detected limb landmarks against the reference projected with the project's own
calibration import, and the reference joints inside the silhouette. Then the frames without a
person, a lost and found track, and broken model files."""

from __future__ import annotations

import importlib.util
from functools import cache
from pathlib import Path

import cv2
import numpy as np
import pytest

from voxpose_common.calibration_import import import_rig
from voxpose_common.camera_models import make_camera
from voxpose_segmentation.person import PersonModel, PersonParams
from voxpose_segmentation.tflite_model import ModelFileError, models_dir

ROOT = Path(__file__).resolve().parents[3]
DATA = ROOT / "bags" / "pose2sim_balancing"
CAMERAS = ("cam01", "cam02", "cam03", "cam04")
# TRC marker -> MediaPipe Pose landmark (the person's left first)
LIMBS = {"LShoulder": 11, "RShoulder": 12, "LElbow": 13, "RElbow": 14, "LWrist": 15, "RWrist": 16,
         "LHip": 23, "RHip": 24, "LKnee": 25, "RKnee": 26, "LAnkle": 27, "RAnkle": 28}
SWAPPED = [1, 0, 3, 2, 5, 4, 7, 6, 9, 8, 11, 10]  # the same joints, left and right exchanged
FAST_FRAMES = 5


@cache
def reference() -> np.ndarray:
    """(100, 12, 3) world positions of LIMBS; TRC (x, y, z) is the calibration's world (z, x, y)."""
    lines = (DATA / "reference_filt_butterworth.trc").read_text().splitlines()
    names = [n for n in lines[3].split("\t")[2:] if n]
    rows = [[float(v) for v in line.split("\t")[2:2 + 3 * len(names)]] for line in lines[5:] if line.strip()]
    xyz = np.array(rows).reshape(len(rows), len(names), 3)
    return xyz[:, [names.index(n) for n in LIMBS]][..., [2, 0, 1]]


@cache
def video(cam: str, n: int) -> tuple[np.ndarray, ...]:
    """The first n RGB frames of a camera."""
    cap = cv2.VideoCapture(str(DATA / f"{cam}.mp4"))
    frames = []
    while len(frames) < n:
        ok, bgr = cap.read()
        if not ok:
            break
        frames.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
    cap.release()
    assert len(frames) == n, f"{cam}: {len(frames)} frames decoded"
    return tuple(frames)


def run_camera(cam: str, n: int) -> dict:
    """The person model on a camera's first n frames: pixel errors (n, 12) against the projected
    reference (and with left and right exchanged), reference joints inside the silhouette (n, 12)."""
    rig = import_rig("toml", [DATA / "Calib_qualisys.toml"])  # 1088 wide for all: cam01/02's videos are 1080
    camera = make_camera(rig.cameras[CAMERAS.index(cam)])
    model = PersonModel()
    err, err_swapped, inside, area = [], [], [], []
    for i, rgb in enumerate(video(cam, n)):
        r = model.process(rgb, stamp=i / 60.0)
        assert r.found, f"{cam} frame {i}: no person"
        uv, _ = camera.project(reference()[i])
        got = r.landmarks[list(LIMBS.values()), :2]
        err.append(np.linalg.norm(got - uv, axis=1))
        err_swapped.append(np.linalg.norm(got[SWAPPED] - uv, axis=1))
        u, v = np.round(uv).astype(int).T
        ok = (u >= 0) & (u < rgb.shape[1]) & (v >= 0) & (v < rgb.shape[0])
        inside.append(np.where(ok, r.silhouette[np.clip(v, 0, rgb.shape[0] - 1), np.clip(u, 0, rgb.shape[1] - 1)] > 0,
                               False))
        area.append(np.count_nonzero(r.silhouette) / r.silhouette.size)
    return {"err": np.array(err), "swapped": np.array(err_swapped), "inside": np.array(inside),
            "area": np.array(area), "counts": model.counts}


@pytest.fixture(scope="module")
def first_frames() -> dict:
    return {cam: run_camera(cam, FAST_FRAMES) for cam in CAMERAS}


# measured on frames 0-4: median 11-18 px (cam03 21: its reference sits 20-40 px right of the
# person in every frame, the calibration's or the reference's doing); left and right exchanged:
# 105-180 px
@pytest.mark.parametrize("cam", CAMERAS)
def test_limb_landmarks_land_on_the_projected_reference(first_frames: dict, cam: str) -> None:
    res = first_frames[cam]
    median = float(np.median(res["err"]))
    assert median < 40.0, f"{cam}: median {median:.1f} px"
    assert float(np.median(res["swapped"])) > 60.0, "left and right exchanged would fit as well"
    assert res["counts"].detector_runs == 1 and res["counts"].landmark_runs == FAST_FRAMES  # tracked


@pytest.mark.parametrize("cam", CAMERAS)
def test_the_reference_joints_lie_inside_the_silhouette(first_frames: dict, cam: str) -> None:
    res = first_frames[cam]
    assert res["inside"].mean() > 0.8, res["inside"].mean(0)  # measured 0.90 (cam03) to 1.0
    assert res["area"].max() < 0.15, res["area"]  # the person, not the frame (measured 4-8 %)


@pytest.mark.parametrize("turn", ["cw", "ccw"])
def test_a_camera_turned_by_90_degrees_gets_a_turned_crop(turn: str) -> None:
    """cam01's frames turned a quarter: the crop turns with the body (measured 13-20 px median,
    crop rotations 96 and -83 degrees); a crop turned the wrong way would hold the person upside down."""
    rig = import_rig("toml", [DATA / "Calib_qualisys.toml"])
    camera = make_camera(rig.cameras[0])
    model = PersonModel()
    for i, rgb in enumerate(video("cam01", 3)):
        h, w = rgb.shape[:2]
        r = model.process(cv2.rotate(rgb, cv2.ROTATE_90_CLOCKWISE if turn == "cw" else cv2.ROTATE_90_COUNTERCLOCKWISE))
        uv, _ = camera.project(reference()[i])
        turned = np.c_[h - 1 - uv[:, 1], uv[:, 0]] if turn == "cw" else np.c_[uv[:, 1], w - 1 - uv[:, 0]]
        assert r.found and r.roi is not None
        assert abs(abs(np.degrees(r.roi.rotation)) - 90.0) < 20.0, np.degrees(r.roi.rotation)
        err = np.linalg.norm(r.landmarks[list(LIMBS.values()), :2] - turned, axis=1)
        assert float(np.median(err)) < 40.0, (i, err)


@pytest.mark.slow
def test_all_frames_of_every_camera() -> None:
    """Every frame: one detection per camera, then tracking; median error per camera (measured
    15, 18, 29, 14 px; cam02 swaps left and right in about 30 frames, as MediaPipe itself does)."""
    for cam in CAMERAS:
        res = run_camera(cam, 100)
        assert res["counts"].detector_runs == 1, res["counts"]
        assert float(np.median(res["err"])) < 40.0, cam
        assert res["inside"].mean() > 0.75, (cam, res["inside"].mean(0))  # measured 0.83 to 0.98


@pytest.fixture(scope="module")
def model() -> PersonModel:
    return PersonModel()


def test_frames_without_a_person_give_nothing_and_no_error(model: PersonModel) -> None:
    model.reset()
    before = model.counts.not_found
    blank = np.zeros((1920, 1080, 3), np.uint8)
    noise = np.random.default_rng(0).integers(0, 256, (480, 640, 3), dtype=np.uint8)
    for img in (blank, noise, noise[..., 0]):
        r = model.process(img)
        assert not r.found and r.roi is None and r.score == 0.0
        assert r.silhouette.shape == img.shape[:2] and r.silhouette.dtype == np.uint8 and not r.silhouette.any()
        assert r.landmarks.shape == (0, 3) and r.visibility.size == 0 and r.presence.size == 0
        assert r.detected  # nobody to track: the detector looked
    assert model.counts.not_found == before + 3


def test_a_lost_person_is_detected_again(model: PersonModel) -> None:
    model.reset()
    frames = video("cam04", 2)
    assert model.process(frames[0]).detected
    tracked = model.process(frames[1])
    assert tracked.found and not tracked.detected
    assert not model.process(np.zeros_like(frames[1])).found  # the tracked crop is empty: lost
    again = model.process(frames[1])
    assert again.found and again.detected
    assert np.abs(again.landmarks[:, :2] - tracked.landmarks[:, :2]).max() < 30.0
    assert set(again.timings_ms) == {"detector", "landmarks", "mask", "total"} and again.timings_ms["detector"] > 0


@pytest.mark.parametrize("which", ["detector_model", "landmark_model"])
def test_missing_or_corrupt_model_files_are_one_line_errors(tmp_path: Path, which: str) -> None:
    missing = tmp_path / "nothing.tflite"
    with pytest.raises(ModelFileError, match=r"nothing\.tflite not found .*voxpose setup") as e:
        PersonModel(PersonParams(**{which: str(missing)}))
    assert "\n" not in str(e.value)
    corrupt = tmp_path / "corrupt.tflite"
    corrupt.write_bytes(b"TFL3" + bytes(range(256)) * 8)
    with pytest.raises(ModelFileError, match=r"corrupt\.tflite is not a readable TFLite model") as e:
        PersonModel(PersonParams(**{which: str(corrupt)}))
    assert "\n" not in str(e.value)
    other = models_dir() / "selfie_segmentation.tflite"  # a real model, not this one
    with pytest.raises(ModelFileError, match=r"is not the expected model") as e:
        PersonModel(PersonParams(**{which: str(other)}))
    assert "\n" not in str(e.value)


def test_setup_installed_the_pinned_models() -> None:
    spec = importlib.util.spec_from_file_location("fetch_models", ROOT / "ros2_ws" / "tools" / "fetch_models.py")
    assert spec is not None and spec.loader is not None
    fetch = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(fetch)
    names = {Path(p).name for p in fetch.MODELS}
    assert {"pose_detection.tflite", "pose_landmark_full.tflite", "selfie_segmentation.tflite"} <= names
    assert fetch.installed(models_dir()), "run ./ros2_ws/voxpose setup"
