"""The parameters of the paper's tracker (node prefix `tracker.`); no ROS."""

from __future__ import annotations

from dataclasses import dataclass, field

from voxpose_common.params import live_param


@dataclass
class EkfParams:
    """Labelling, measurement, loss, correction, multilevel and prior settings of the EKF tracker."""

    min_voxels: int = live_param(20, "a grid with fewer occupied voxels has no person in view")
    label_gate: float = live_param(3.5, "Mahalanobis distance beyond which a voxel is unexplained by every part")
    min_sigma: float = live_param(0.04, "floor on the parts' standard deviations in the labelling, m (0.8 of a "
                                        "50 mm voxel)")
    min_part_voxels: int = live_param(3, "a part with fewer labelled voxels is not measured in the frame")
    contested_ratio: float = live_param(1.5, "a voxel nearly as near (within this ratio of distances) a part of the "
                                             "other leg is not used to measure either (0: off)")
    contested_share: float = live_param(0.3, "... unless more than this share of the part's voxels are contested "
                                             "(legs together)")
    adjust_iterations: int = live_param(8, "first frame: relabel-and-update rounds after the acquisition's update")
    max_unexplained: float = live_param(0.25, "loss: more unexplained voxels than this fraction ...")
    min_head_score: float = live_param(0.05, "... or the crust score at the tracked head below this ...")
    loss_frames: int = live_param(2, "... for this many frames in a row: the model is lost and re-acquired")
    innovation_gate: float = live_param(25.0, "normalised innovation squared per degree of freedom above which an "
                                              "update is rejected")
    max_dt: float = live_param(0.5, "a longer gap between frames re-acquires the model, s")
    clock_jump: float = live_param(1.0, "a stamp this far before the previous frame's resets the tracker, s (a "
                                        "smaller step back is a stale frame)")
    verify_nis: float = live_param(0.12, "normalised innovation per degree of freedom above which acquisition "
                                         "checks the torso's orientation (0: never)")
    verify_angle_deg: float = live_param(30.0, "... and the model is re-initialised when its lateral axis is this "
                                               "far from acquisition's, degrees")
    verify_cooldown: int = live_param(5, "frames between two such checks (each costs an acquisition)")
    torso_roll: bool = live_param(True, "measure the torso's roll from its voxels when their cross-section is "
                                        "elongated")
    torso_round_ratio: float = live_param(1.4, "... by more than this ratio of its standard deviations")
    multilevel: bool = live_param(True, "the multilevel model (paper section 6): per limb region the level of "
                                        "detail the voxels support; false: always the 10-part model")
    min_region_voxels: int = live_param(6, "a limb with fewer labelled voxels is merged into the torso (coarse)")
    straight_deviation: float = live_param(0.07, "a limb bent less than this (its middle off its end-to-end line, "
                                                 "over its length) is straight (intermediate level)")
    straight_band: float = live_param(0.01, "... with this dead band either side")
    level_frames: int = live_param(2, "frames of consistent evidence before a region changes level")
    tie_straight: float = live_param(0.05, "intermediate level: the two parts of a limb share their orientation, "
                                           "sigma of the tie (quaternion components)")
    tie_coarse: float = live_param(0.3, "coarse level: a limb hangs along the torso, sigma of the tie")
    leg_bend_prior: float = live_param(0.2, "full level: sigma of a weak tie of the calf's to the thigh's "
                                            "orientation (0: none)")
    arm_bend_prior: float = live_param(0.3, "full level: sigma of a weak tie of the lower to the upper arm's "
                                            "orientation (0: none)")
    size_prior_sigma: float = live_param(0.01, "sigma of the priors holding the parts' lengths and the torso's width "
                                               "near anthropometry, m (0: none)")
    size_prior_axes: dict = field(default_factory=lambda: {"torso": (1, 2)})  # part kind -> axes (default: (2,))


def paper_params() -> EkfParams:
    """The paper's tracker alone: the 10-part model, no innovation check, no straight-limb priors."""
    return EkfParams(multilevel=False, verify_nis=0.0, leg_bend_prior=0.0, arm_bend_prior=0.0)
