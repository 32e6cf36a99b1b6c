"""Tracker node: voxpose/voxels -> voxpose/body_pose, voxpose/body_markers, voxpose/labelled_voxels,
and the TF frames: the rig's cameras on /tf_static, the tracked body on /tf (voxpose_common.tf_frames).

One BodyPose per VoxelGrid, with the grid's stamp and frame: NO_PERSON for an (almost) empty grid,
INITIALIZING when the model was (re-)acquired in this frame, TRACKING, or LOST when the frame was
skipped (a grid that cannot be one person, `hull.*`, included). A grid beyond the limits
(`grid.*`, the rig's capture volume and cameras) is a counted drop before it is unpacked, with no
BodyPose. `method` picks the tracker (voxpose_tracker.factory: ekf, paper, fit) and the node
declares that method's parameters only. With `method: fit` and `silhouettes: true` it also hears
every rig camera's <camera>/silhouette and fits each grid to the silhouettes it was carved from
(VoxelGrid.camera_stamps) as well as to the hull.
"""

from __future__ import annotations

from voxpose_common.dds import limit_blas_threads

limit_blas_threads()  # before numpy: threaded BLAS is slower here

import sys  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from functools import partial  # noqa: E402

import numpy as np  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import CompressedImage, Image, PointCloud2, PointField  # noqa: E402
from tf2_msgs.msg import TFMessage  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from voxpose_common.body import UNLABELLED  # noqa: E402
from voxpose_common.breakdown import Breakdown  # noqa: E402
from voxpose_common.camera_models import make_camera  # noqa: E402
from voxpose_common.image_conversions import ImageFormatError, silhouette_to_array  # noqa: E402
from voxpose_common.params import param, param_fields  # noqa: E402
from voxpose_common.qos import STAGE_INPUT_QOS, stage_qos  # noqa: E402
from voxpose_common.rig import Rig, RigError, load_rig  # noqa: E402
from voxpose_common.ros_node import DropCounter, LiveParameters, StageTimer, declare_params, run_node  # noqa: E402
from voxpose_common.stamps import stamp_to_ns  # noqa: E402
from voxpose_common.tf_frames import DEFAULT_PREFIX, body_frames, camera_frames  # noqa: E402
from voxpose_common.volume import capture_volume  # noqa: E402
from voxpose_common.voxel_conversions import (  # noqa: E402
    GridLimitError,
    GridLimits,
    camera_stamps_ns,
    check_grid_header,
    fill_point_cloud,
    msg_to_grid,
)
from voxpose_msgs.msg import BodyPose, Keypoints2D, VoxelGrid  # noqa: E402
from voxpose_tracker.contract import LOST, STATE_NAMES, TRACKING, TrackResult, Views  # noqa: E402
from voxpose_tracker.factory import DEFAULT_METHOD, METHODS, PARAM_GROUPS, default_params, make_tracker  # noqa: E402
from voxpose_tracker.pose_messages import marker_array, pose_message, tf_message  # noqa: E402
from voxpose_tracker.views import ViewsBuffer, keypoints_from_msg  # noqa: E402

KEYPOINTS_EXPECTED_S = 2.0  # a camera that sent keypoints this recently is waited for
NO_KEYPOINTS_AFTER = 10  # grids fitted without a camera's keypoints after which the node says so (once)


@dataclass
class TrackerSettings:
    """The node's own parameters (read-only; the tracker's are its method's dataclasses)."""

    method: str = param(DEFAULT_METHOD, "tracking method: 'fit' (the default: whole-body skeleton fit to the hull, the "
                                        "silhouettes and the keypoints), 'ekf' (the paper's tracker with the "
                                        "multilevel model and corrections: acquisition, EKF, Mahalanobis labelling) "
                                        "or 'paper' (the paper's tracker alone)", choices=METHODS)
    publish_labelled_voxels: bool = param(True, "also publish voxpose/labelled_voxels (PointCloud2 with a label "
                                                "field)")
    silhouettes: bool = param(True, "method 'fit': fit the model to the silhouettes each grid was carved from (every "
                                    "rig camera's <camera>/silhouette) as well as to the hull; needs rig_file")
    rig_file: str = param("", "rig calibration file (contract section 2): the cameras of the silhouettes, the "
                              "capture volume and the camera names a grid may have")
    room_min: list = param([0.0, 0.0, 0.0], "capture volume the grids must lie in, min corner (m), as carving's: "
                                            "both corners [0, 0, 0]: the rig's volume, else where every camera sees")
    room_max: list = param([0.0, 0.0, 0.0], "capture volume the grids must lie in, max corner (m)")
    silhouette_transport: str = param("raw", "raw: sensor_msgs/Image (mono8) on each camera's silhouette topic; "
                                             "compressed: its /compressed (as carving's)", choices=("raw", "compressed"))
    silhouette_wait: float = param(0.1, "how long a grid waits for the silhouettes it was carved from (and their "
                                        "keypoints) that are still on their way, s", minimum=0.0)
    keypoints: bool = param(True, "method 'fit' with silhouettes: also hear every rig camera's keypoints (voxpose_msgs/"
                                  "Keypoints2D on <camera>/keypoints, from segmentation's methods 'auto' and 'person') and fit the "
                                  "joints to them; a camera's keypoints are waited for once it has sent some")
    publish_tf: bool = param(True, "publish TF: the tracked body's joints and parts on /tf (a pose that is tracking or "
                                   "initializing, stamped as the pose) and, given rig_file, world -> each camera's "
                                   "optical frame on /tf_static")
    tf_prefix: str = param(DEFAULT_PREFIX, "prefix of the body's TF frames: <prefix>joint/<joint> and "
                                           "<prefix>part/<part>, children of the rig's frame_id")


def method_parameter_names() -> dict[str, set[str]]:
    """Every method's parameter names (prefix.field)."""
    return {m: {f"{prefix}.{name}" for prefix, cls in groups for name, _ in param_fields(cls)}
            for m, groups in PARAM_GROUPS.items()}


class TrackerNode(Node):
    """Acquisition, EKF adjustment and tracking of one person's articulated model."""

    def __init__(self) -> None:
        super().__init__("tracker")
        settings = declare_params(self, TrackerSettings)
        self.method = settings.method
        # the method's gates, noise and fit weights apply live (ros2 param set); the node's own
        # settings are read-only
        self.live = LiveParameters(self)
        defaults = default_params(self.method)
        groups = {prefix: declare_params(self, cls, prefix, self.live, defaults=defaults[prefix])
                  for prefix, cls in PARAM_GROUPS[self.method]}
        self._refuse_other_methods()
        self.tracker = make_tracker(self.method, groups)
        self.get_logger().info(f"tracking method: {self.method}")
        self.publish_labelled = settings.publish_labelled_voxels
        self.drops = DropCounter(self)
        self.timer = StageTimer("tracker")
        self.breakdown = Breakdown("tracker")
        self.limits = declare_params(self, GridLimits, "grid")
        rig = self._load_rig(settings)
        self.input_qos, self.output_qos = stage_qos(self, STAGE_INPUT_QOS)
        self.pub = self.create_publisher(BodyPose, "voxpose/body_pose", self.output_qos)
        self.pub_markers = self.create_publisher(MarkerArray, "voxpose/body_markers", self.output_qos)
        self.pub_labelled = self.create_publisher(PointCloud2, "voxpose/labelled_voxels", self.output_qos)
        self.sub = self.create_subscription(VoxelGrid, "voxpose/voxels",
                                            self.breakdown.callback("voxels", self.on_voxels), self.input_qos)
        self.tf_prefix = settings.tf_prefix
        self.pub_tf = self._publish_tf_static(rig) if settings.publish_tf else None
        self.views: ViewsBuffer | None = None
        self.pending: VoxelGrid | None = None  # a grid waiting for the silhouettes it was carved from
        self.pending_since = 0.0  # time.monotonic() when it began to wait
        self.wait = settings.silhouette_wait
        self.keypoints_seen: dict[str, float] = {}  # camera -> time.monotonic() of its last keypoints
        self.listen_keypoints = settings.keypoints
        self.grids_fitted = 0  # (bad ones too)
        if self.method == "fit" and settings.silhouettes:
            self.views = self._subscribe_silhouettes(settings, rig)
            if self.views is not None:
                self.create_timer(max(0.5 * self.wait, 0.005), self.breakdown.callback("flush timer", self._flush_pending))
        self.state: int | None = None
        self.states = {name: 0 for name in STATE_NAMES.values()}
        self.live.activate()

    def _refuse_other_methods(self) -> None:
        """A parameter given for another method than this node's is refused, in one line."""
        names = method_parameter_names()
        own = names[self.method]
        for name in sorted(getattr(self, "_parameter_overrides", {})):
            others = [m for m, n in names.items() if name in n and name not in own]
            if others:
                self.get_logger().error(f"parameter {name} belongs to method '{others[0]}', not to this node's method "
                                        f"'{self.method}': ignored")

    def _load_rig(self, s: TrackerSettings) -> Rig | None:
        """The rig; its capture volume and camera names become the grids' limits."""
        if not s.rig_file:
            self.get_logger().info(f"no rig_file: grids are checked against sane maxima only (within "
                                   f"{self.limits.max_distance:g} m of the world origin)")
            return None
        try:
            rig = load_rig(s.rig_file)
            lo, hi, source = capture_volume(rig, [make_camera(c) for c in rig.cameras], s.room_min, s.room_max)
        except (RigError, ValueError) as exc:
            self.get_logger().error(f"cannot use rig_file: {exc}; grids are checked against sane maxima only")
            return None
        self.limits.volume, self.limits.cameras = (lo, hi), frozenset(rig.names)
        self.get_logger().info(f"grids must lie in {np.round(lo, 3).tolist()} to {np.round(hi, 3).tolist()} m "
                               f"({source}) widened by {self.limits.volume_margin:g} m: carving's volume, unless "
                               "its room_min / room_max are not the tracker's")
        return rig

    def _publish_tf_static(self, rig: Rig | None):
        """The /tf publisher; the rig's cameras on /tf_static, once (transient local, as tf2_ros's
        static broadcaster: late subscribers get them)."""
        if rig is not None:
            static_qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                    durability=DurabilityPolicy.TRANSIENT_LOCAL)
            self.pub_tf_static = self.create_publisher(TFMessage, "/tf_static", static_qos)
            self.pub_tf_static.publish(tf_message(camera_frames(rig), self.get_clock().now().to_msg()))
        return self.create_publisher(TFMessage, "/tf", self.output_qos)

    def _subscribe_silhouettes(self, s: TrackerSettings, rig: Rig | None) -> ViewsBuffer | None:
        """Every rig camera's silhouette topic, as carving subscribes them."""
        if rig is None:
            self.get_logger().warn("method fit with silhouettes needs a usable rig_file: fitting the hull only")
            return None
        buffer = ViewsBuffer({c.name: make_camera(c) for c in rig.cameras})
        for c in rig.cameras:
            topic = c.silhouette_topic.lstrip("/")
            if s.silhouette_transport == "compressed":
                self.create_subscription(CompressedImage, topic + "/compressed", self.breakdown.callback(
                    "silhouette", partial(self.on_silhouette, c.name)), self.input_qos)
            else:
                self.create_subscription(Image, topic, self.breakdown.callback(
                    "silhouette", partial(self.on_silhouette, c.name)), self.input_qos)
            if s.keypoints:
                self.create_subscription(Keypoints2D, c.keypoints_topic.lstrip("/"), self.breakdown.callback(
                    "keypoints", partial(self.on_keypoints, c.name)), self.input_qos)
        self.get_logger().info(f"fitting the silhouettes of {', '.join(rig.names)} as well as the hull"
                               + (" (and their keypoints, where a camera sends them)" if s.keypoints else ""))
        return buffer

    def on_keypoints(self, camera: str, msg: Keypoints2D) -> None:
        if self.views is None:
            return
        try:
            why = self.views.add_keypoints(camera, stamp_to_ns(msg.header.stamp), keypoints_from_msg(msg))
        except ValueError as exc:
            why = f"{camera}: {exc}"
        if why:
            self.drops.drop("bad_keypoints", why)
            return
        if camera not in self.keypoints_seen:
            self.get_logger().info(f"{camera}: keypoints arrive: fitted as well")
        self.keypoints_seen[camera] = time.monotonic()
        if self.pending is not None and self._set_complete(self.pending):
            self.on_voxels(self._take_pending())

    def on_silhouette(self, camera: str, msg: Image | CompressedImage) -> None:
        if self.views is None:
            return
        cam = self.views.cameras.get(camera)
        try:
            sil = silhouette_to_array(msg, shape=(cam.height, cam.width) if cam is not None else None)
        except ImageFormatError as exc:
            self.drops.drop("bad_silhouette", f"{camera}: {exc}")
            return
        why = self.views.add(camera, stamp_to_ns(msg.header.stamp), sil)
        if why:
            self.drops.drop("bad_silhouette", f"{camera}: {why}")
            return
        if self.pending is not None and self._set_complete(self.pending):
            self.on_voxels(self._take_pending())

    def _set_complete(self, msg: VoxelGrid) -> bool:
        """Every silhouette the grid was carved from is here, and the keypoints of those images from
        the cameras that send keypoints. Over the first grids, once some camera has sent keypoints but
        not yet all, every camera's are waited for: the model acquired from some cameras' keypoints
        alone can take the wrong sides and keep them."""
        assert self.views is not None
        now = time.monotonic()
        senders = {c for c, t in self.keypoints_seen.items() if now - t <= KEYPOINTS_EXPECTED_S}
        if senders and self.grids_fitted < NO_KEYPOINTS_AFTER and len(self.keypoints_seen) < len(self.views.cameras):
            senders |= set(msg.cameras_used)
        return not self.views.missing(list(msg.cameras_used), camera_stamps_ns(msg), senders)

    def _take_pending(self) -> VoxelGrid:
        msg, self.pending = self.pending, None
        assert msg is not None
        return msg

    def _flush_pending(self) -> None:
        """A grid whose silhouettes did not all come within silhouette_wait: fitted with those that did."""
        if self.pending is not None and time.monotonic() - self.pending_since >= self.wait:
            self.on_voxels(self._take_pending(), waited=True)

    def on_voxels(self, msg: VoxelGrid, waited: bool = False) -> None:
        if not waited:
            try:  # before it can wait or push a waiting grid out
                check_grid_header(msg, self.limits)
            except GridLimitError as exc:
                self.drops.drop("grid_beyond_limits", str(exc))
                return
        if self.views is not None and not waited:
            if self.pending is not None:  # the next grid is here: the waiting one goes with what it has
                self.on_voxels(self._take_pending(), waited=True)
            if not self._set_complete(msg):
                self.pending, self.pending_since = msg, time.monotonic()  # its silhouettes are on their way
                return
        start = time.monotonic()
        self.grids_fitted += 1
        with self.timer.measure():
            self._on_voxels(msg)
        self.breakdown.frame(stamp_to_ns(msg.header.stamp), start)

    def _on_voxels(self, msg: VoxelGrid) -> None:
        bd = self.breakdown
        try:
            with bd.section("convert"):
                grid = msg_to_grid(msg, self.limits)
        except ValueError as exc:
            self.drops.drop("bad_grid", str(exc))
            return
        stamp_ns = stamp_to_ns(msg.header.stamp)
        stamp = stamp_ns * 1e-9
        counts = {k: self.tracker.counters[k] for k in ("clock_jumps", "implausible", "non_finite")}
        views: Views | None = None
        if self.views is not None:
            views = self.views.views_for(grid.cameras_used, grid.camera_stamps_ns)
            if views is None:
                self.drops.drop("silhouettes_missing", "fewer than 2 of the silhouettes the grid was carved from "
                                                       "arrived: the hull alone fitted in this frame")
        if (self.views is not None and self.listen_keypoints and not self.keypoints_seen
                and self.grids_fitted == NO_KEYPOINTS_AFTER):  # (none has come since the first grid)
            self.get_logger().info(f"no camera sends keypoints ({NO_KEYPOINTS_AFTER} grids so far): the fit runs "
                                   "on the hull and the silhouettes alone until one does")
        try:
            with bd.section("core"):
                res = self.tracker.process(grid, stamp, views)
        except Exception as exc:  # noqa: BLE001 - a bad frame must not take the node down
            self.drops.drop("tracker_error", f"{type(exc).__name__}: {exc}; model reset")
            self.tracker.reset()
            res = TrackResult(LOST, event="internal error: frame skipped")
        if res.stale:
            self.drops.drop("stale_stamp", res.event)
        for key, reason in (("implausible", "implausible_grid"), ("non_finite", "non_finite_pose")):
            if self.tracker.counters[key] > counts[key]:
                self.drops.drop(reason, res.event)
        if self.tracker.counters["clock_jumps"] > counts["clock_jumps"]:
            self.get_logger().warn(f"{res.event} ({self.tracker.counters['clock_jumps']} so far)")
        self.states[STATE_NAMES[res.state]] += 1
        if res.state != self.state or (res.reacquired and res.state != TRACKING):
            self.get_logger().info(f"{STATE_NAMES[res.state]}: {res.event}" if res.event else STATE_NAMES[res.state])
            self.state = res.state
        with bd.section("publish voxpose/body_pose"):
            pose = pose_message(res, msg.header, int(grid.occupancy.sum()), len(grid.cameras_used))
            self.pub.publish(pose)
        self._publish_extras(msg, grid, res, pose)

    def _publish_extras(self, msg: VoxelGrid, grid, res: TrackResult, pose: BodyPose) -> None:
        """Markers, TF and the labelled voxels, each built only while somebody subscribes."""
        bd = self.breakdown
        if self.pub_markers.get_subscription_count():
            with bd.section("publish voxpose/body_markers"):
                self.pub_markers.publish(marker_array(pose))
        if self.pub_tf is not None and self.pub_tf.get_subscription_count():
            with bd.section("publish /tf"):
                frames = body_frames(pose, self.tf_prefix)
                if frames:
                    self.pub_tf.publish(tf_message(frames, msg.header.stamp))
        # (not the voxels of a grid that is not one person: there may be millions)
        if self.publish_labelled and self.pub_labelled.get_subscription_count():
            with bd.section("publish voxpose/labelled_voxels"):
                idx = grid.occupied_indices() if not res.implausible else np.empty((0, 3), int)
                labels = (res.labels if res.labels is not None and len(res.labels) == len(idx)
                          else np.full(len(idx), UNLABELLED))
                cloud = PointCloud2(header=msg.header)
                self.pub_labelled.publish(fill_point_cloud(cloud, PointField, grid.centres(idx),
                                                           labels.astype(np.uint8)))

    def destroy_node(self) -> None:
        self.timer.print_summary()
        self.breakdown.print_summary()
        print(f"[tracker] final: states {self.states}, counters {self.tracker.counters}, "
              f"dropped input {dict(self.drops.counts)}", file=sys.stderr, flush=True)
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run_node(TrackerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
