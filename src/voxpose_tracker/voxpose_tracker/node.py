"""Tracker node: voxpose/voxels -> voxpose/body_pose, voxpose/body_markers, voxpose/labelled_voxels.

One BodyPose per VoxelGrid, with the grid's stamp and frame: NO_PERSON for an (almost) empty grid,
INITIALIZING when the model was (re-)acquired in this frame (paper section 3, then the EKF's
first-frame adjustment), TRACKING, or LOST when the frame was skipped (head not accepted, model
lost and not re-acquired, stamp not after the previous one). Parameters are the fields of the
core's parameter classes under the prefixes tracker., acquisition., model. and noise. (fit_tracker.
and fit. for `method: fit`, which with `silhouettes: true` also hears every rig camera's
<camera>/silhouette and fits each grid to its set's silhouettes as well as to the hull).
"""

from __future__ import annotations

from voxpose_common.dds import limit_blas_threads

limit_blas_threads()  # before numpy: threaded BLAS is slower here

import sys  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from functools import partial  # noqa: E402

import numpy as np  # noqa: E402
from geometry_msgs.msg import Point  # noqa: E402
from rclpy.node import Node  # noqa: E402
from sensor_msgs.msg import CompressedImage, Image, PointCloud2, PointField  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402

from voxpose_common.body import FULL_MODEL_PARTS, JOINT_NAMES, PART_COLOURS_RGB, REGION_NAMES, SKELETON  # noqa: E402
from voxpose_common.camera_models import make_camera  # noqa: E402
from voxpose_common.image_conversions import ImageFormatError, silhouette_to_array  # noqa: E402
from voxpose_common.params import ParamInfo, param  # noqa: E402
from voxpose_common.qos import STAGE_INPUT_QOS, stage_qos  # noqa: E402
from voxpose_common.rig import RigError, load_rig  # noqa: E402
from voxpose_common.ros_node import DropCounter, LiveParameters, StageTimer, declare_params, run_node  # noqa: E402
from voxpose_common.rotations import quaternion_to_msg  # noqa: E402
from voxpose_common.stamps import stamp_to_ns  # noqa: E402
from voxpose_common.voxel_conversions import fill_point_cloud, msg_to_grid  # noqa: E402
from voxpose_msgs.msg import BodyPart, BodyPose, VoxelGrid  # noqa: E402
from voxpose_tracker.acquisition import AcquisitionParams  # noqa: E402
from voxpose_tracker.body_model import SHAPES, ModelParams  # noqa: E402
from voxpose_tracker.ekf import NoiseParams  # noqa: E402
from voxpose_tracker.fit_tracker import FitTracker, FitTrackerParams  # noqa: E402
from voxpose_tracker.multilevel import LEVEL_FULL, LEVEL_INTERMEDIATE, REGION_PART, REGIONS  # noqa: E402
from voxpose_tracker.silhouette_set import SilhouetteBuffer  # noqa: E402
from voxpose_tracker.skeleton_fit import Cameras, FitParams  # noqa: E402
from voxpose_tracker.tracker import LOST, STATE_NAMES, TRACKING, Tracker, TrackerParams, TrackResult  # noqa: E402

PARAM_GROUPS = (("tracker", TrackerParams), ("acquisition", AcquisitionParams), ("model", ModelParams),
                ("noise", NoiseParams))
FIT_GROUPS = (("fit_tracker", FitTrackerParams), ("fit", FitParams))  # method "fit" (issue 14)
METHODS = ("ekf", "fit")


# every field of the tracker's parameter dataclasses is a parameter prefix.field, applied live,
# non-negative (fields may say more with voxpose_common.params.param)
@dataclass
class TrackerSettings:
    """The node's own parameters (read-only; the tracker's are its cores' dataclasses)."""

    method: str = param("ekf", "tracking method: 'ekf' (the paper's: acquisition, EKF, Mahalanobis labelling, "
                               "multilevel model) or 'fit' (whole-body skeleton fit, issue 14)", choices=METHODS)
    publish_labelled_voxels: bool = param(True, "also publish voxpose/labelled_voxels (PointCloud2 with a label "
                                                "field)")
    silhouettes: bool = param(True, "method 'fit': fit the model to every camera's silhouette (<camera>/silhouette, "
                                    "what carving carves) as well as to the hull; needs rig_file")
    rig_file: str = param("", "rig calibration file (contract section 2): the cameras of the silhouettes")
    silhouette_transport: str = param("raw", "raw: sensor_msgs/Image (mono8) on each camera's silhouette topic; "
                                             "compressed: its /compressed (as carving's)", choices=("raw", "compressed"))
    silhouette_slop: float = param(0.02, "seconds between a grid's stamp and a silhouette's for it to be fitted",
                                   minimum=0.0)
    silhouette_wait: float = param(0.1, "seconds a grid waits for the silhouettes of its set still on their way",
                                   minimum=0.0)


TRACKER_PARAM = ParamInfo("{cls}.{field} (voxpose_tracker, see README)", minimum=0, live=True)


def pose_message(res: TrackResult, header, voxel_count: int, cameras_used: int) -> BodyPose:
    """BodyPose (contract section 4) from a tracker result: the model's parts at each region's level
    (full: its two parts; intermediate: one part for the whole limb, PART_ARM_LEFT ...; coarse:
    none, the limb is in the torso blob) and its joints (a coarse region's distal joints are not
    estimated); parts flagged `measured` when voxels measured them."""
    msg = BodyPose(header=header)
    msg.tracking_state = res.state
    msg.head_score = float(res.head_score)
    msg.voxel_count = int(voxel_count)
    msg.unexplained_fraction = float(res.unexplained_fraction)
    msg.cameras_used = int(cameras_used)
    cfg, centroids = res.config, res.centroids
    if cfg is None or centroids is None or not res.joints:
        return msg
    levels = res.levels or dict.fromkeys(REGIONS, LEVEL_FULL)
    hidden = {i for region, parts in REGIONS.items() if levels[region] != LEVEL_FULL for i in parts}
    for i, name in enumerate(FULL_MODEL_PARTS):
        if i in hidden:
            continue
        part = BodyPart(name=name, id=i, shape=SHAPES[i])
        _fill_part(part, centroids[i], cfg.q[i], cfg.l[i])
        part.voxel_count = int(res.measured.get(i, 0))
        part.measured = i in res.measured
        if i in res.covariance:
            part.covariance_diagonal = [float(v) for v in res.covariance[i]]
        msg.parts.append(part)
    for region, (u, lo) in REGIONS.items():
        if levels[region] == LEVEL_INTERMEDIATE:  # one part for the whole (straight) limb
            lu, ll = cfg.l[u, 2], cfg.l[lo, 2]
            part = BodyPart(name=region, id=REGION_PART[region], shape=BodyPart.SHAPE_CYLINDER)
            c = (lu * centroids[u] + ll * centroids[lo]) / (lu + ll)
            _fill_part(part, c, cfg.q[u], np.array([cfg.l[u, 0], cfg.l[u, 1], lu + ll]))
            part.voxel_count = int(res.measured.get(u, 0) + res.measured.get(lo, 0))
            part.measured = part.voxel_count > 0
            msg.parts.append(part)
    for name in JOINT_NAMES:
        if name in res.joints:
            msg.joint_names.append(name)
            p = res.joints[name]
            msg.joint_positions.append(Point(x=float(p[0]), y=float(p[1]), z=float(p[2])))
    msg.region_names = list(REGION_NAMES)
    msg.region_levels = [int(levels.get(r, LEVEL_FULL)) for r in REGION_NAMES]
    return msg


def _fill_part(part: BodyPart, centroid: np.ndarray, q: np.ndarray, half: np.ndarray) -> None:
    part.pose.position.x, part.pose.position.y, part.pose.position.z = (float(v) for v in centroid)
    quaternion_to_msg(q / np.linalg.norm(q), part.pose.orientation)
    part.half_lengths.x, part.half_lengths.y, part.half_lengths.z = (float(v) for v in half)


def marker_array(pose: BodyPose) -> MarkerArray:
    """RViz markers: each part as an ellipsoid (sphere marker) or cylinder, the joints and the
    skeleton; a DELETEALL first so that parts of a lost model disappear."""
    out = MarkerArray()
    out.markers.append(Marker(header=pose.header, action=Marker.DELETEALL))
    for part in pose.parts:
        m = Marker(header=pose.header, ns="parts", id=int(part.id), action=Marker.ADD)
        m.type = Marker.SPHERE if part.shape == BodyPart.SHAPE_ELLIPSOID else Marker.CYLINDER
        m.pose = part.pose
        m.scale.x, m.scale.y, m.scale.z = 2 * part.half_lengths.x, 2 * part.half_lengths.y, 2 * part.half_lengths.z
        r, g, b = PART_COLOURS_RGB[part.id % len(PART_COLOURS_RGB)]
        m.color.r, m.color.g, m.color.b, m.color.a = float(r), float(g), float(b), 0.6 if part.measured else 0.3
        out.markers.append(m)
    if pose.joint_names:
        joints = dict(zip(pose.joint_names, pose.joint_positions, strict=True))
        pts = Marker(header=pose.header, ns="joints", id=0, type=Marker.SPHERE_LIST, action=Marker.ADD)
        pts.scale.x = pts.scale.y = pts.scale.z = 0.04
        pts.color.r, pts.color.g, pts.color.b, pts.color.a = 0.1, 0.1, 0.1, 1.0
        pts.pose.orientation.w = 1.0
        pts.points = list(pose.joint_positions)
        lines = Marker(header=pose.header, ns="skeleton", id=0, type=Marker.LINE_LIST, action=Marker.ADD)
        lines.scale.x = 0.015
        lines.color.r, lines.color.g, lines.color.b, lines.color.a = 1.0, 1.0, 1.0, 1.0
        lines.pose.orientation.w = 1.0
        for a, b in SKELETON:
            if a in joints and b in joints:
                lines.points += [joints[a], joints[b]]
        out.markers += [pts, lines]
    return out


class TrackerNode(Node):
    """Acquisition, EKF adjustment and tracking of one person's articulated model."""

    def __init__(self) -> None:
        super().__init__("tracker")
        settings = declare_params(self, TrackerSettings)
        self.method = settings.method
        # the tracker's gates, noise and fit weights apply live (ros2 param set); method and the rest
        # are read-only
        self.live = LiveParameters(self)
        groups = {prefix: declare_params(self, cls, prefix, self.live, TRACKER_PARAM)
                  for prefix, cls in PARAM_GROUPS + FIT_GROUPS}
        self.tracker: FitTracker | Tracker
        if self.method == "fit":
            self.tracker = FitTracker(groups["fit_tracker"], groups["fit"], groups["acquisition"])
        else:
            self.tracker = Tracker(groups["tracker"], groups["acquisition"], groups["model"], groups["noise"])
        self.get_logger().info(f"tracking method: {self.method}")
        self.publish_labelled = settings.publish_labelled_voxels
        self.drops = DropCounter(self)
        self.timer = StageTimer("tracker")
        self.input_qos, self.output_qos = stage_qos(self, STAGE_INPUT_QOS)
        self.pub = self.create_publisher(BodyPose, "voxpose/body_pose", self.output_qos)
        self.pub_markers = self.create_publisher(MarkerArray, "voxpose/body_markers", self.output_qos)
        self.pub_labelled = self.create_publisher(PointCloud2, "voxpose/labelled_voxels", self.output_qos)
        self.sub = self.create_subscription(VoxelGrid, "voxpose/voxels", self.on_voxels, self.input_qos)
        self.silhouettes: SilhouetteBuffer | None = None
        self.pending: VoxelGrid | None = None  # a grid waiting for its set's silhouettes
        self.pending_since = 0.0  # time.monotonic() when it began to wait
        self.slop_ns, self.wait = int(settings.silhouette_slop * 1e9), settings.silhouette_wait
        if self.method == "fit" and settings.silhouettes:
            self.silhouettes = self._subscribe_silhouettes(settings)
            if self.silhouettes is not None:
                self.create_timer(max(0.5 * self.wait, 0.005), self._flush_pending)
        self.state: int | None = None
        self.states = {name: 0 for name in STATE_NAMES.values()}
        self.live.activate()

    def _subscribe_silhouettes(self, s: TrackerSettings) -> SilhouetteBuffer | None:
        """Every rig camera's silhouette topic, as carving subscribes them."""
        if not s.rig_file:
            self.get_logger().warn("method fit with silhouettes needs rig_file: fitting the hull only")
            return None
        try:
            rig = load_rig(s.rig_file)
            buffer = SilhouetteBuffer({c.name: make_camera(c) for c in rig.cameras})
        except (RigError, ValueError) as exc:
            self.get_logger().error(f"cannot use rig_file for the silhouettes: {exc}; fitting the hull only")
            return None
        for c in rig.cameras:
            topic = c.silhouette_topic.lstrip("/")
            if s.silhouette_transport == "compressed":
                self.create_subscription(CompressedImage, topic + "/compressed", partial(self.on_silhouette, c.name),
                                         self.input_qos)
            else:
                self.create_subscription(Image, topic, partial(self.on_silhouette, c.name), self.input_qos)
        self.get_logger().info(f"fitting the silhouettes of {', '.join(rig.names)} as well as the hull")
        return buffer

    def on_silhouette(self, camera: str, msg: Image | CompressedImage) -> None:
        if self.silhouettes is None:
            return
        try:
            sil = silhouette_to_array(msg)
        except ImageFormatError as exc:
            self.drops.drop("bad_silhouette", f"{camera}: {exc}")
            return
        why = self.silhouettes.add(camera, stamp_to_ns(msg.header.stamp), sil)
        if why:
            self.drops.drop("bad_silhouette", f"{camera}: {why}")
            return
        if self.pending is not None and self._set_complete(self.pending):
            self.on_voxels(self._take_pending())

    def _set_complete(self, msg: VoxelGrid) -> bool:
        assert self.silhouettes is not None
        have = self.silhouettes.matching(stamp_to_ns(msg.header.stamp), self.slop_ns)
        return all(name in have for name in msg.cameras_used if name in self.silhouettes.recent)

    def _take_pending(self) -> VoxelGrid:
        msg, self.pending = self.pending, None
        assert msg is not None
        return msg

    def _flush_pending(self) -> None:
        """A grid whose silhouettes did not all come within silhouette_wait: fitted with those that did."""
        if self.pending is not None and time.monotonic() - self.pending_since >= self.wait:
            self.on_voxels(self._take_pending(), waited=True)

    def on_voxels(self, msg: VoxelGrid, waited: bool = False) -> None:
        if self.silhouettes is not None and not waited:
            if self.pending is not None:  # the next grid is here: the waiting one goes with what it has
                self.on_voxels(self._take_pending(), waited=True)
            if not self._set_complete(msg):
                self.pending, self.pending_since = msg, time.monotonic()  # its silhouettes are on their way
                return
        with self.timer.measure():
            self._on_voxels(msg)

    def _on_voxels(self, msg: VoxelGrid) -> None:
        try:
            grid = msg_to_grid(msg)
        except ValueError as exc:
            self.drops.drop("bad_grid", str(exc))
            return
        stamp_ns = stamp_to_ns(msg.header.stamp)
        stamp = stamp_ns * 1e-9
        jumps = self.tracker.counters["clock_jumps"]
        cameras: Cameras | None = None
        if self.silhouettes is not None:
            cameras = self.silhouettes.cameras_for(stamp_ns, self.slop_ns)
            if cameras is None:
                self.drops.drop("silhouettes_missing", "fewer than 2 cameras' silhouettes match the grid's stamp: "
                                                       "the hull alone fitted in this frame")
        try:
            if isinstance(self.tracker, FitTracker) and cameras is not None:
                res = self.tracker.process(grid, stamp, cameras)
            else:
                res = self.tracker.process(grid, stamp)
        except Exception as exc:  # noqa: BLE001 - a bad frame must not take the node down
            self.drops.drop("tracker_error", f"{type(exc).__name__}: {exc}; model reset")
            self.tracker.reset()
            res = TrackResult(LOST, event="internal error: frame skipped")
        if res.stale:
            self.drops.drop("stale_stamp", res.event)
        if self.tracker.counters["clock_jumps"] > jumps:
            self.get_logger().warn(f"{res.event} ({self.tracker.counters['clock_jumps']} so far)")
        self.states[STATE_NAMES[res.state]] += 1
        if res.state != self.state or (res.reacquired and res.state != TRACKING):
            self.get_logger().info(f"{STATE_NAMES[res.state]}: {res.event}" if res.event else STATE_NAMES[res.state])
            self.state = res.state
        pose = pose_message(res, msg.header, int(grid.occupancy.sum()), len(grid.cameras_used))
        self.pub.publish(pose)
        self.pub_markers.publish(marker_array(pose))
        if self.publish_labelled:
            idx = grid.occupied_indices()
            labels = res.labels if res.labels is not None and len(res.labels) == len(idx) else np.full(len(idx), 255)
            cloud = PointCloud2(header=msg.header)
            self.pub_labelled.publish(fill_point_cloud(cloud, PointField, grid.centres(idx), labels.astype(np.uint8)))

    def destroy_node(self) -> None:
        self.timer.print_summary()
        print(f"[tracker] final: states {self.states}, counters {self.tracker.counters}, "
              f"dropped input {dict(self.drops.counts)}", file=sys.stderr, flush=True)
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run_node(TrackerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
