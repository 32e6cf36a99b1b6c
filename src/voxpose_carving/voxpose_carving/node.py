"""Carving node: N silhouette topics -> voxpose/voxels (VoxelGrid) and voxpose/voxels/points.

Silhouettes are grouped by an approximate-time synchroniser (message_filters semantics), carved
through the cameras' lookup tables over the person's bounding volume, and published with the
stamp of the newest silhouette of the set. With min_cameras < N, a camera that stalls for more
than camera_timeout is left out and the grid says which cameras it was carved from.
Extrinsics can change at run time (pan/tilt): geometry_msgs/TransformStamped on
<camera>/extrinsics, the world -> camera transform (x_c = R x_w + T: rotation R, translation T);
with use_camera_info, intrinsics from <camera>/camera_info. Either is checked first
(voxpose_carving.inputs): what is not a rotation, a sane translation or a camera matrix is a counted
drop, and the camera keeps what it had.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from functools import partial

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import TransformStamped
from rclpy.node import Node
from rclpy.qos import HistoryPolicy
from sensor_msgs.msg import CameraInfo, CompressedImage, Image, PointCloud2, PointField

from voxpose_carving.carve import VoxelCarver
from voxpose_carving.inputs import extrinsics_from, intrinsics_from
from voxpose_carving.sync import ApproximateTimeSync
from voxpose_common.breakdown import Breakdown
from voxpose_common.camera_models import make_camera
from voxpose_common.image_conversions import ImageFormatError, ImageSizeError, silhouette_to_array
from voxpose_common.params import param
from voxpose_common.qos import STAGE_INPUT_QOS, stage_qos
from voxpose_common.rig import CameraSpec, RigError, load_rig
from voxpose_common.ros_node import DropCounter, StageTimer, declare_params, run_node
from voxpose_common.stamps import set_stamp, stamp_to_ns
from voxpose_common.volume import capture_volume
from voxpose_common.voxel_conversions import fill_point_cloud, grid_to_msg
from voxpose_msgs.msg import VoxelGrid


@dataclass
class CarvingSettings:
    """The carving node's parameters."""

    rig_file: str = param("", "rig calibration file (contract section 2)")
    voxel_size: float = param(0.05, "voxel edge length, metres")
    room_min: list = param([0.0, 0.0, 0.0], "volume of interest, min corner (m); both corners [0, 0, 0]: the rig's "
                                            "volume, else where every camera sees, above the floor")
    room_max: list = param([0.0, 0.0, 0.0], "volume of interest, max corner (m)")
    slop: float = param(0.02, "seconds within which silhouettes belong to one set")
    queue_size: int = param(30, "silhouettes kept per camera while waiting for a set")
    min_cameras: int = param(0, "cameras needed for a set (0: all of the rig)")
    camera_timeout: float = param(0.5, "seconds without a silhouette after which a camera is left out")
    clock_jump: float = param(1.0, "seconds a camera's stamps may step back before the synchroniser resets (a "
                                   "corrected clock); less is an out-of-order (stale) silhouette")
    coarse_to_fine: bool = param(True, "decide whole blocks first (same result, faster)")
    use_camera_info: bool = param(False, "replace a camera's intrinsics by its CameraInfo (plumb_bob)")
    silhouette_transport: str = param("raw", "raw: sensor_msgs/Image (mono8) on each camera's silhouette topic; "
                                             "compressed: sensor_msgs/CompressedImage (PNG) on <silhouette "
                                             "topic>/compressed, 0.5 kB instead of 77 kB a frame (across hosts)",
                                      choices=("raw", "compressed"))
    publish_points: bool = param(True, "also publish voxpose/voxels/points")
    max_camera_distance: float = param(1000.0, "extrinsics that put a camera farther than this from the world "
                                                "origin (|T|) are refused, m", minimum=0.0)


STOPPED_SETS_S = 2.0  # every camera delivering and no set for this long: the stamps' offsets are logged


class CarvingNode(Node):
    """Subscribes every camera's silhouette, publishes one voxel grid per synchronised set."""

    def __init__(self) -> None:
        super().__init__("carving")
        p = declare_params(self, CarvingSettings)
        rig_file, voxel_size, room_min, room_max = p.rig_file, p.voxel_size, p.room_min, p.room_max
        slop, queue_size, timeout, clock_jump = p.slop, p.queue_size, p.camera_timeout, p.clock_jump
        self.min_cameras, self.coarse_to_fine, use_info = p.min_cameras, p.coarse_to_fine, p.use_camera_info
        self.transport, self.publish_points = p.silhouette_transport, p.publish_points
        self.max_camera_distance = p.max_camera_distance
        self.input_qos, self.output_qos = stage_qos(self, STAGE_INPUT_QOS)
        self.drops = DropCounter(self)
        self.timer = StageTimer("carving")
        self.breakdown = Breakdown("carving")
        self.frame_id = "world"
        self.pub = self.create_publisher(VoxelGrid, "voxpose/voxels", self.output_qos)
        self.pub_points = self.create_publisher(PointCloud2, "voxpose/voxels/points", self.output_qos)
        self.carver: VoxelCarver | None = None
        if not rig_file:
            self.get_logger().error("no rig_file parameter: carving is idle until restarted with one")
            return
        try:
            self.rig = load_rig(rig_file)
            cameras = [make_camera(c) for c in self.rig.cameras]
            room_min, room_max, source = capture_volume(self.rig, cameras, room_min, room_max)
            self.carver = VoxelCarver(cameras, room_min, room_max, voxel_size)
            self.get_logger().info(f"volume of interest {np.round(room_min, 3).tolist()} to "
                                   f"{np.round(room_max, 3).tolist()} m ({source})")
        except (RigError, ValueError) as exc:
            self.get_logger().error(f"cannot carve: {exc}; carving is idle")
            return
        n = len(self.rig.cameras)
        k = self.min_cameras if 0 < self.min_cameras <= n else n
        # offline (lossless) processing releases sets in stamp order even when cameras lag each other
        # (and keeps up to 300 silhouettes a camera: a camera that lags must not push others out)
        ordered = self.input_qos.history == HistoryPolicy.KEEP_ALL
        if ordered:
            queue_size = max(queue_size, 300)
        self.sync = ApproximateTimeSync(self.rig.names, queue_size=queue_size, slop_ns=int(slop * 1e9),
                                        min_streams=k, stall_timeout_ns=int(timeout * 1e9), ordered=ordered,
                                        clock_jump_ns=int(clock_jump * 1e9))
        self.frame_id = self.rig.frame_id
        self.live_cameras = set(self.rig.names)
        self.out_of_step: set[str] = set()
        self.last_set_ns: int | None = None
        self._without_logged: dict[tuple[str, ...], float] = {}  # missing cameras -> when last logged
        self.subs = []
        for c in self.rig.cameras:
            if self.transport == "compressed":
                self.subs.append(self.create_subscription(CompressedImage, c.silhouette_topic.lstrip("/") + "/compressed",
                                                          self._timed("silhouette", partial(self.on_silhouette, c.name)),
                                                          self.input_qos))
            else:
                self.subs.append(self.create_subscription(Image, c.silhouette_topic.lstrip("/"),
                                                          self._timed("silhouette", partial(self.on_silhouette, c.name)),
                                                          self.input_qos))
            self.subs.append(self.create_subscription(TransformStamped, f"{c.name}/extrinsics",
                                                      partial(self.on_extrinsics, c.name), 10))
            if use_info:
                self.subs.append(self.create_subscription(CameraInfo, c.camera_info_topic.lstrip("/"),
                                                          partial(self.on_camera_info, c.name), 10))
        self.create_timer(10.0, self._timed("report timer", self.report))
        self.create_timer(max(0.05, timeout / 2), self._timed("poll timer", self.poll))  # a silent camera's waiting sets
        self.get_logger().info(f"carving {n} cameras ({', '.join(self.rig.names)}), {k} needed, "
                               f"{voxel_size * 1000:.0f} mm voxels, grid {self.carver.shape}")

    def _timed(self, name: str, fn):
        return self.breakdown.callback(name, fn)

    def on_silhouette(self, camera: str, msg: Image | CompressedImage) -> None:
        if self.carver is None:
            return
        cam = self.carver.cameras[camera]
        try:  # the rig camera's size, checked before the data is read or decoded
            with self.breakdown.section("convert"):
                sil = silhouette_to_array(msg, shape=(cam.height, cam.width))
        except ImageSizeError as exc:
            self.drops.drop("wrong_size", f"{camera}: {exc}, the rig's")
            return
        except ImageFormatError as exc:
            self.drops.drop("bad_silhouette", f"{camera}: {exc}")
            return
        before, jumps = self.sync.counts["stale"], self.sync.counts["clock_jumps"]
        now = self.get_clock().now().nanoseconds
        with self.breakdown.section("sync"):
            done = self.sync.add(camera, stamp_to_ns(msg.header.stamp), sil, now)
        self._log_liveness(now)
        if self.sync.out_of_step.keys() != self.out_of_step:
            for name in sorted(self.sync.out_of_step.keys() - self.out_of_step):
                self.get_logger().warn(
                    f"{name}: stamps {self.sync.out_of_step[name] / 1e9:+.3f} s off the other cameras' (modulo a "
                    f"frame period; slop "
                    f"{self.sync.slop_ns / 1e9:.3f} s): left out until they agree; are the hosts' clocks apart? "
                    "(README: Across hosts)")
            for name in sorted(self.out_of_step - self.sync.out_of_step.keys()):
                self.get_logger().info(f"{name}: stamps agree with the other cameras' again: carved again")
            self.out_of_step = set(self.sync.out_of_step)
        if done is None:
            self._warn_if_sets_stopped(now)
        else:
            self.last_set_ns = now
        if self.sync.counts["stale"] > before:
            self.drops.drop("stale_stamp", f"{camera}: stamp older than the last carved set")
        if self.sync.counts["clock_jumps"] > jumps:
            self.get_logger().warn(f"{camera}: stamps jumped back by {self.sync.last_jump_ns / 1e9:.3f} s (clock "
                                   f"reset?): synchroniser reset ({self.sync.counts['clock_jumps']} so far)")
        if done is not None:
            self._carve_timed(done)

    def _carve_timed(self, done) -> None:
        start = time.monotonic()
        with self.timer.measure():
            self.carve_and_publish(done)
        self.breakdown.frame(done.stamp_ns, start)

    def _log_liveness(self, now: int) -> None:
        """Say when a camera (its host, its link) went silent, or came back."""
        live = set(self.sync.live(now))
        if live == self.live_cameras:
            return
        lost, back = sorted(self.live_cameras - live), sorted(live - self.live_cameras)
        if lost:
            self.get_logger().warn(f"no silhouette from {', '.join(lost)} for {self.sync.stall_timeout_ns / 1e9:.1f} s: "
                                   f"left out while {self.sync.min_streams} of {len(self.rig.names)} cameras remain")
        if back:
            self.get_logger().info(f"{', '.join(back)} delivering again: carved again")
        self.live_cameras = live

    def poll(self) -> None:
        """Carve the sets that a camera falling silent completes while nothing else arrives (the
        paced player of an offline run waits for their poses)."""
        if self.carver is None:
            return
        now = self.get_clock().now().nanoseconds
        for done in self.sync.poll(now):  # (carve_and_publish says which cameras it carves without)
            self.last_set_ns = now
            self._carve_timed(done)

    def _warn_if_sets_stopped(self, now: int) -> None:
        """Every camera delivers but no set has completed for 2 s: say how far apart the stamps
        are (the usual cause: the hosts' clocks, or a slop below the cameras' jitter)."""
        if self.last_set_ns is None:
            self.last_set_ns = now  # (the first silhouette: the wait starts)
        if now - self.last_set_ns < STOPPED_SETS_S * 1e9:
            return
        if len(self.sync.live(now)) < len(self.rig.names):
            return  # a camera is silent: that is logged already
        ref = self.rig.names[0]
        off = self.sync.offsets(ref)
        apart = ", ".join([f"{n} {o / 1e9:+.3f} s" for n, o in off.items()]
                          + [f"{n} {o / 1e9:+.3f} s (hardly a stamp within {ref}'s recent ones)"
                             for n, o in self.sync.apart(ref).items()])
        self.get_logger().warn(f"no frame set for {(now - self.last_set_ns) / 1e9:.1f} s although every camera "
                               f"delivers: stamps against {ref}'s (modulo a frame period): {apart} (slop "
                               f"{self.sync.slop_ns / 1e9:.3f} s); "
                               "are the hosts' clocks apart? (README: Across hosts)", throttle_duration_sec=5.0)

    def carve_and_publish(self, done) -> None:
        if self.carver is None:
            return
        bd = self.breakdown
        try:
            with bd.section("core"):
                grid = self.carver.carve(done.messages, coarse_to_fine=self.coarse_to_fine)
        except ValueError as exc:
            self.drops.drop("carve_error", str(exc))
            return
        if len(done.messages) < len(self.rig.cameras):
            missing = tuple(sorted(set(self.rig.names) - set(done.messages)))
            now = time.monotonic()
            if now - self._without_logged.get(missing, -1e9) >= 5.0:  # each set of missing cameras on its own throttle
                self._without_logged[missing] = now
                self.get_logger().warn(f"carving without {', '.join(missing)} ({len(done.messages)} cameras)")
        with bd.section("publish voxpose/voxels"):
            out = grid_to_msg(grid, VoxelGrid())
            set_stamp(out.header.stamp, done.stamp_ns)
            out.camera_stamps = [Time() for _ in grid.cameras_used]  # which silhouettes the grid came from
            for t, name in zip(out.camera_stamps, grid.cameras_used, strict=True):
                set_stamp(t, done.stamps[name])
            out.header.frame_id = self.frame_id
            self.pub.publish(out)
        if self.publish_points and self.pub_points.get_subscription_count():  # built only for a subscriber
            with bd.section("publish voxpose/voxels/points"):
                pts = fill_point_cloud(PointCloud2(), PointField, grid.centres())
                pts.header = out.header
                self.pub_points.publish(pts)

    def on_extrinsics(self, camera: str, msg: TransformStamped) -> None:
        if self.carver is None:
            return
        try:  # the previous extrinsics stay unless the new ones are a rotation and a sane translation
            R, T = extrinsics_from(msg.transform, self.max_camera_distance)
        except ValueError as exc:
            self.drops.drop("bad_extrinsics", f"{camera}: {exc}; the previous extrinsics kept")
            return
        self.carver.set_extrinsics(camera, R, T)
        self.get_logger().info(f"{camera}: new extrinsics")

    def on_camera_info(self, camera: str, msg: CameraInfo) -> None:
        if self.carver is None:
            return
        spec = self.rig.camera(camera)
        try:
            K, D = intrinsics_from(msg, spec)
        except ValueError as exc:
            self.drops.drop("bad_camera_info", f"{camera}: {exc}; the previous intrinsics kept")
            return
        if spec.model == "pinhole" and np.allclose(spec.intrinsics["K"], K) and np.allclose(spec.intrinsics["D"], D):
            return
        current = self.carver.cameras[camera]
        new = CameraSpec(camera, spec.width, spec.height, "pinhole", {"K": K, "D": D}, current.R, current.T)
        self.rig.cameras[self.rig.names.index(camera)] = new
        self.carver.set_camera(make_camera(new))
        self.get_logger().info(f"{camera}: intrinsics from CameraInfo")

    def destroy_node(self) -> None:
        self.timer.print_summary()
        self.breakdown.print_summary()
        if self.carver is not None:
            c = self.sync.counts  # printed: the context may already be shut down (Ctrl-C)
            print(f"[carving] final: sets {c['sets']} (partial {c['partial_sets']}), unused silhouettes "
                  f"{c['dropped']}, stale {c['stale']}, clock jumps {c['clock_jumps']}, held {len(self.sync.ready)}, dropped input {dict(self.drops.counts)}",
                  file=sys.stderr, flush=True)
        super().destroy_node()

    def report(self) -> None:
        c = self.sync.counts
        self.get_logger().info(f"sets {c['sets']} (partial {c['partial_sets']}), unused silhouettes {c['dropped']}, "
                               f"dropped input {dict(self.drops.counts)}")


def main(args: list[str] | None = None) -> int:
    return run_node(CarvingNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
