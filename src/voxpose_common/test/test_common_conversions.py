"""Conversions against independent computations (brute-force loops, hand-built cases)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from voxpose_common.image_conversions import ImageFormatError, image_to_array
from voxpose_common.rig import RigError, parse_rig
from voxpose_common.voxel_conversions import Grid, pack_occupancy, surface_voxels, unpack_occupancy


def test_packed_bits_follow_the_documented_layout() -> None:
    rng = np.random.default_rng(0)
    occ = rng.random((5, 4, 3)) > 0.5
    data = pack_occupancy(occ)
    nx, ny, _ = occ.shape
    for (i, j, k), v in np.ndenumerate(occ):  # brute force: n = i + nx (j + ny k), LSB first
        n = i + nx * (j + ny * k)
        assert bool(data[n // 8] >> (n % 8) & 1) == v
    np.testing.assert_array_equal(unpack_occupancy(data, occ.shape), occ)
    with pytest.raises(ValueError):
        unpack_occupancy(data[:-1], occ.shape)


def test_surface_voxels_brute_force() -> None:
    rng = np.random.default_rng(1)
    occ = rng.random((6, 7, 5)) > 0.3
    surf = surface_voxels(occ)
    for (i, j, k), v in np.ndenumerate(occ):
        nbrs = [(i + d[0], j + d[1], k + d[2]) for d in [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)]]
        empty = any(not (0 <= a < 6 and 0 <= b < 7 and 0 <= c < 5) or not occ[a, b, c] for a, b, c in nbrs)
        assert surf[i, j, k] == (v and empty)


def test_grid_indices_and_centres_in_flat_order() -> None:
    occ = np.zeros((3, 2, 2), bool)
    occ[2, 0, 0] = occ[0, 1, 0] = occ[1, 0, 1] = True
    g = Grid(occ, np.array([1.0, 2.0, 3.0]), 0.5)
    np.testing.assert_array_equal(g.occupied_indices(), [[2, 0, 0], [0, 1, 0], [1, 0, 1]])
    np.testing.assert_allclose(g.centres()[0], [1.0 + 2.5 * 0.5, 2.25, 3.25])


def _img(enc: str, w: int, h: int, step: int, nbytes: int):
    return SimpleNamespace(encoding=enc, width=w, height=h, step=step, data=bytes(i % 256 for i in range(nbytes)))


def test_image_to_array_bgr_is_reordered_and_padding_skipped() -> None:
    msg = _img("bgr8", 2, 2, 8, 16)  # 2 bytes of row padding
    arr = image_to_array(msg)
    assert arr.shape == (2, 2, 3)
    assert list(arr[0, 0]) == [2, 1, 0] and list(arr[1, 0]) == [10, 9, 8]


@pytest.mark.parametrize(("msg", "needle"), [
    (_img("rgb16", 2, 2, 12, 24), "unsupported encoding"),
    (_img("rgb8", 4, 2, 6, 12), "step"),
    (_img("rgb8", 2, 2, 6, 11), "bytes"),
    (_img("mono8", 0, 2, 0, 0), "empty"),
])
def test_bad_images_raise_a_clear_error(msg, needle) -> None:
    with pytest.raises(ImageFormatError, match=needle):
        image_to_array(msg)


CAM = {"name": "cam0", "width": 320, "height": 240, "model": "tsai", "f": 0.006, "kappa1": 1200.0, "cx": 160, "cy": 120,
       "sx": 1.0, "dx": 2e-5, "dy": 2e-5, "R": [1, 0, 0, 0, 1, 0, 0, 0, 1], "T": [0, 0, 4]}


@pytest.mark.parametrize(("change", "needle"), [
    ({"model": "fisheye"}, "model"),
    ({"R": [1, 0, 0, 0, 1, 0, 0, 0, 2]}, "rotation"),
    ({"T": [0, 0]}, "T"),
    ({"f": -1.0}, "f must be positive"),
    ({"width": "wide"}, "width"),
])
def test_bad_rig_files_name_the_problem(change, needle) -> None:
    bad = dict(CAM, **change)
    with pytest.raises(RigError, match=needle):
        parse_rig({"cameras": [bad, dict(CAM, name="cam1")]})


@pytest.mark.parametrize(("drop", "said"), [
    (("width",), "camera 'cam0': 'width' is missing"),
    (("width", "height"), "camera 'cam0': 'width' and 'height' are missing"),
    (("T",), "camera 'cam0': T missing"),
    (("kappa1",), "the Tsai model needs kappa1: missing"),
])
def test_a_missing_rig_field_is_called_missing(drop, said) -> None:
    bad = {k: v for k, v in CAM.items() if k not in drop}
    with pytest.raises(RigError) as err:
        parse_rig({"cameras": [bad, dict(CAM, name="cam1")]})
    assert said in str(err.value), str(err.value)


def test_a_count_of_one_number_is_singular() -> None:
    with pytest.raises(RigError, match=r"f: expected 1 number, got 'x'"):
        parse_rig({"cameras": [dict(CAM, f="x"), dict(CAM, name="cam1")]})


def test_rig_needs_two_unique_cameras() -> None:
    with pytest.raises(RigError, match="two or more"):
        parse_rig({"cameras": [CAM]})
    with pytest.raises(RigError, match="unique"):
        parse_rig({"cameras": [CAM, CAM]})
    rig = parse_rig({"frame_id": "world", "cameras": [CAM, dict(CAM, name="cam1", image_topic="/x/img")]})
    assert rig.camera("cam1").image_topic == "/x/img" and rig.camera("cam0").silhouette_topic == "/cam0/silhouette"


def test_keypoints_topic_defaults_and_round_trips() -> None:
    rig = parse_rig({"cameras": [CAM, dict(CAM, name="cam1", keypoints_topic="/pose/cam1_kp")]})
    assert rig.camera("cam0").keypoints_topic == "/cam0/keypoints"
    assert rig.camera("cam1").keypoints_topic == "/pose/cam1_kp"
    d = rig.to_dict()
    assert "keypoints_topic" not in d["cameras"][0] and d["cameras"][1]["keypoints_topic"] == "/pose/cam1_kp"
    assert parse_rig(d).camera("cam1").keypoints_topic == "/pose/cam1_kp"


def test_domain_claims_are_exclusive_and_released(tmp_path, monkeypatch) -> None:
    """Two runs never get the same ROS domain; a released (or dead) run's domain is free again."""
    import os
    import subprocess
    import sys

    from voxpose_common.dds import claim_domain

    monkeypatch.setenv("VOXPOSE_LOCK_DIR", str(tmp_path))
    a = claim_domain(candidates=range(215, 218))
    b = claim_domain(candidates=range(215, 218))
    assert a.domain_id != b.domain_id
    # another process sees both taken and gets the third; with all three held it is refused
    code = ("import sys; from voxpose_common.dds import claim_domain; "
            "l = claim_domain(candidates=range(215, 218)); print(l.domain_id); "
            "\ntry:\n    claim_domain(candidates=range(215, 218))\nexcept RuntimeError:\n    print('full')")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env={**os.environ}, check=True)
    third, full = out.stdout.split()
    assert int(third) not in (a.domain_id, b.domain_id) and full == "full"
    a.close()
    with claim_domain(candidates=range(215, 218)) as c:
        assert c.domain_id == a.domain_id  # released, and the dead child's lock went with it
    assert claim_domain(42).domain_id == 42  # a requested domain is joined, not claimed
    b.close()


def test_compressed_silhouettes_are_lossless_small_pngs() -> None:
    """A silhouette as a 1-bit PNG (issue 18): Pillow, an independent PNG reader, and
    compressed_to_array give the mask back exactly; the message is a few hundred bytes."""
    import io

    from PIL import Image as PILImage

    from voxpose_common.image_conversions import compressed_to_array, silhouette_to_compressed

    rng = np.random.default_rng(3)
    yy, xx = np.mgrid[:240, :320]
    for _ in range(5):
        cy, cx, ry, rx = rng.uniform(60, 180), rng.uniform(80, 240), rng.uniform(20, 90), rng.uniform(10, 40)
        sil = np.where(((yy - cy) / ry) ** 2 + ((xx - cx) / rx) ** 2 <= 1, 255, 0).astype(np.uint8)
        sil[rng.integers(0, 240, 30), rng.integers(0, 320, 30)] = 255  # specks
        msg = silhouette_to_compressed(SimpleNamespace(data=b"", format=""), sil)
        assert msg.format == "mono8; png compressed mono8"
        assert len(msg.data) < 2000 < 77_000
        via_pil = np.array(PILImage.open(io.BytesIO(msg.data)).convert("L"))
        np.testing.assert_array_equal(via_pil, sil)
        np.testing.assert_array_equal(compressed_to_array(msg), sil)
    # foreground is anything > 0: the mask is 0 / 255 whatever the input's levels
    msg = silhouette_to_compressed(SimpleNamespace(data=b"", format=""), np.eye(8, dtype=np.uint8) * 3)
    np.testing.assert_array_equal(compressed_to_array(msg), np.eye(8, dtype=np.uint8) * 255)


def test_silhouette_messages_of_either_transport_decode_to_one_channel() -> None:
    """silhouette_to_array (carving's and the tracker's input): a mono8 Image, or a CompressedImage
    (1-bit PNG) giving the same mask; colour in either form is refused with the reason."""
    from voxpose_common.image_conversions import array_to_compressed, silhouette_to_array, silhouette_to_compressed

    sil = np.zeros((6, 8), np.uint8)
    sil[1:4, 2:6] = 255
    raw = SimpleNamespace(encoding="mono8", width=8, height=6, step=8, data=sil.tobytes())
    packed = silhouette_to_compressed(SimpleNamespace(data=b"", format=""), sil)
    np.testing.assert_array_equal(silhouette_to_array(raw), sil)
    np.testing.assert_array_equal(silhouette_to_array(packed), sil)
    with pytest.raises(ImageFormatError, match="colour, not mono8"):
        silhouette_to_array(array_to_compressed(SimpleNamespace(data=b"", format=""), np.zeros((6, 8, 3), np.uint8), "png"))
    with pytest.raises(ImageFormatError):
        silhouette_to_array(_img("rgb8", 8, 6, 24, 144))
