"""The parameters of the whole-body fit (node prefixes `fit.` for the fit's terms and
`fit_tracker.` for the tracking around it); no ROS."""

from __future__ import annotations

from dataclasses import dataclass

from voxpose_common.params import live_param


@dataclass
class FitParams:
    """The terms of one frame's fit: their scales (sigmas), robust losses and tolerances."""

    sigma_voxel: float = live_param(0.05, "scale of an occupied voxel's distance outside the model, m")
    voxel_robust: float = live_param(0.08, "Cauchy scale of the voxel term: voxels this far outside every capsule "
                                           "pull half as much, m")
    voxel_tol: float = live_param(0.0, "distance beyond half a voxel outside a capsule that costs nothing, m")
    voxel_count: int = live_param(400, "the voxel term weighs as much as this many voxels, whatever their number")
    sigma_inside: float = live_param(0.02, "scale of the model's axis points lying outside the hull, m")
    inside_tol: float = live_param(0.4, "an axis point this near an occupied voxel centre is inside, in voxels")
    sigma_bone: float = live_param(0.015, "scale of a bone length's departure from anthropometry, m")
    sigma_spine: float = live_param(0.015, "scale of the shoulders' midpoint off the hip-neck line, m")
    sigma_across: float = live_param(0.15, "scale of the cosine between the shoulder (or hip) line and the spine")
    sigma_knee: float = live_param(0.02, "scale of a knee in front of the hip-ankle line (knees bend backwards), m")
    sigma_height: float = live_param(0.03, "scale of the body height's departure from its prior, m")
    sigma_pixel_inside: float = live_param(0.02, "scale of an axis point outside a silhouette, m at the point's "
                                                 "depth")
    sigma_pixel_cover: float = live_param(0.04, "scale of a silhouette pixel outside every projected capsule, m")
    pixel_robust: float = live_param(0.08, "Cauchy scale of the silhouette coverage term, m")
    pixel_stride: int = live_param(4, "silhouette pixels sampled on a grid of this spacing for the coverage term, px")
    sigma_girth: float = live_param(1e-4, "scale of the prior on the torso's and limbs' girth factors (radii over "
                                          "the lean adult's)")
    sigma_keypoint: float = live_param(0.01, "scale of a joint's distance from its keypoint's ray, m at the joint's depth")
    keypoint_robust: float = live_param(0.05, "Cauchy scale of the keypoint term: a joint this far from its keypoint's "
                                             "ray pulls half as much, m")
    min_keypoint_confidence: float = live_param(0.5, "keypoints of lower confidence (visibility x presence) are "
                                                     "not used", maximum=1.0)
    working_resolution: int = live_param(320, "the image terms see each camera's silhouette with its longer side "
                                              "resampled to at most this many pixels (0: the camera's own)")
    iterations: int = live_param(6, "Gauss-Newton iterations of a fit when the caller does not say")
    damping: float = live_param(1e-3, "Levenberg-Marquardt damping, relative to the normal matrix's diagonal")


@dataclass
class FitTrackerParams:
    """Acquisition by hypotheses, tracking from the prediction, checks and re-acquisition."""

    min_voxels: int = live_param(20, "a grid with fewer occupied voxels has no person in view")
    headings: int = live_param(8, "acquisition: body headings tried, evenly spaced")
    hull_iterations: int = live_param(2, "acquisition and fresh fits: Gauss-Newton iterations of each hypothesis "
                                         "fitted to the hull alone (which ranks them)")
    acquire_iterations: int = live_param(8, "acquisition: Gauss-Newton iterations of each of the best hypotheses "
                                            "fitted again with the silhouettes (of all of them without)")
    refine_iterations: int = live_param(8, "acquisition: further iterations of the best hypothesis")
    track_iterations: int = live_param(4, "tracking: iterations per frame")
    velocity_damping: float = live_param(0.5, "prediction: share of the last frame's limb motion (about the body's) "
                                              "carried on")
    sigma_motion: float = live_param(0.12, "scale of a limb joint's departure from its prediction, m per 1/15 s")
    sigma_motion_torso: float = live_param(0.06, "the same for the head, neck, shoulders and hips, m per 1/15 s")
    min_explained: float = live_param(0.55, "loss: a model explaining fewer of the occupied voxels than this "
                                            "fraction ...")
    max_outside: float = live_param(0.02, "... or whose axis lies this far outside the hull on average, m ...")
    loss_frames: int = live_param(2, "... for this many frames in a row is re-acquired")
    min_explained_acquire: float = live_param(0.35, "an acquisition explaining fewer of the voxels than this "
                                                    "fraction: the frame is skipped (LOST)")
    check_every: int = live_param(10, "frames between checks of the mirrored and limb-swapped alternatives (0: never)")
    switch_margin: float = live_param(0.2, "an alternative or a fresh fit is taken when its cost is lower by this "
                                           "fraction")
    max_dt: float = live_param(0.5, "after a longer gap between frames the model is fitted afresh from the last "
                                     "one (and the keypoints' skeleton), else acquired anew, s")
    clock_jump: float = live_param(1.0, "a stamp this far before the previous frame's resets the tracker, s (a "
                                        "smaller step back is a stale frame)")
    max_fit_voxels: int = live_param(400, "the fit uses an even subsample of at most this many occupied voxels")
    min_head_score: float = live_param(0.05, "loss also when the crust score at the model's head falls below this")
    fresh_fits_per_frame: int = live_param(0, "a fresh whole-body fit while tracking fits this many of its "
                                              "candidates to each frame's hull and ends on the frame its last "
                                              "is in (0: all in the frame it starts)")
    reacquire_every: int = live_param(30, "frames between fresh whole-body fits compared with the tracked model "
                                          "(0: never)")
    height_sigma_acquire: float = live_param(0.12, "scale of the body height prior at acquisition (from the hull), m")
    height_sigma_track: float = live_param(0.002, "the same afterwards, about the running value, m")
    girth_sigma_track: float = live_param(0.002, "scale of the girth factors' prior while tracking")
    min_coverage: float = live_param(0.95, "with silhouettes: a fresh whole-body fit at once when fewer of the "
                                           "sampled silhouette pixels than this fraction are near the model (0: only "
                                           "every reacquire_every frames)")
    camera_hypotheses: int = live_param(4, "with silhouettes: acquisition fits every hypothesis to the hull and this "
                                           "many of the best again with the silhouettes")
    keypoint_agree: float = live_param(0.1, "with keypoints: a joint is triangulated from the largest subset of "
                                            "cameras whose keypoints' rays all pass within this distance of it, m")
    keypoint_mirror_margin: float = live_param(0.3, "with keypoints: a camera's left and right are exchanged for the "
                                                    "frame when the prediction explains the exchanged labels better "
                                                    "by this fraction; when most cameras do, the model is mirrored "
                                                    "instead (0: never)", maximum=1.0)
    keypoint_joints: int = live_param(8, "with keypoints: acquisition tries the triangulated skeleton and its mirror "
                                         "image beside the standing hypotheses (a fresh fit while tracking: those two "
                                         "alone) when at least this many joints are triangulated")
