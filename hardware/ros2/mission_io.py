"""What the vineprune node offers on ROS 2: operator services (std_srvs/Trigger start, pause, resume, stop)
and what it publishes: pruning points (visualization_msgs/MarkerArray, labelled ``Plant.Region.Order``), the
fused cloud (sensor_msgs/PointCloud2 with ``class_id`` and ``instance`` fields), a JSON snapshot of the tree
per tick and the mission events (std_msgs/String), and from the node's start, at ``status_hz``, the mission's status
(std_msgs/String JSON, latched) and ``/diagnostics`` (diagnostic_msgs/DiagnosticArray: arm, camera, shears, mission).
Plain data in; the tree lives in ``mission.ros_mission``."""

from __future__ import annotations

import json
import logging
from collections.abc import Callable
from typing import Any, cast

import numpy as np

from core.frames import BASE
from hardware.ros2.config import MissionNodeConfig
from hardware.ros2.convert import s_to_stamp
from hardware.ros2.runtime import RosRuntime, qos

log = logging.getLogger(__name__)

STATUS_COLOURS = {"planned": (1.0, 0.85, 0.1), "executed": (0.1, 0.85, 0.2), "missed": (0.9, 0.1, 0.1)}
CLOUD_FIELDS = (("x", 0, "f4"), ("y", 4, "f4"), ("z", 8, "f4"), ("instance", 12, "i4"), ("region", 16, "i4"),
                ("class_id", 20, "u1"))
CLOUD_POINT_STEP = 24


def cloud_message(points: np.ndarray, class_id: np.ndarray, instance: np.ndarray, region: np.ndarray | None = None,
                  frame_id: str = BASE, stamp_s: float = 0.0):
    """A PointCloud2 with fields x, y, z (float32, m), instance (int32), region (int32) and class_id (uint8;
    ``perception.types.CLASS_IDS``, 0 unknown)."""
    from sensor_msgs.msg import PointCloud2, PointField

    n = len(points)
    dtype = np.dtype({"names": [f[0] for f in CLOUD_FIELDS], "formats": [f[2] for f in CLOUD_FIELDS],
                      "offsets": [f[1] for f in CLOUD_FIELDS], "itemsize": CLOUD_POINT_STEP})
    arr = np.zeros(n, dtype=dtype)
    if n:
        pts = np.asarray(points, float).reshape(-1, 3)
        arr["x"], arr["y"], arr["z"] = pts[:, 0], pts[:, 1], pts[:, 2]
        arr["instance"] = np.asarray(instance).reshape(-1)
        arr["region"] = -1 if region is None else np.asarray(region).reshape(-1)
        arr["class_id"] = np.asarray(class_id).reshape(-1)
    kinds = {"f4": PointField.FLOAT32, "i4": PointField.INT32, "u1": PointField.UINT8}
    msg = PointCloud2()
    msg.header.frame_id = frame_id
    msg.header.stamp = s_to_stamp(stamp_s)
    msg.height, msg.width = 1, n
    msg.fields = [PointField(name=name, offset=off, datatype=kinds[fmt], count=1) for name, off, fmt in CLOUD_FIELDS]
    msg.is_bigendian = False
    msg.point_step = CLOUD_POINT_STEP
    msg.row_step = CLOUD_POINT_STEP * n
    msg.is_dense = True
    msg.data = arr.tobytes()
    return msg


def read_cloud(msg) -> np.ndarray:
    """The structured array of a cloud written by ``cloud_message`` (for tests and tools)."""
    dtype = np.dtype({"names": [f.name for f in msg.fields],
                      "formats": [{7: "f4", 5: "i4", 2: "u1"}[f.datatype] for f in msg.fields],
                      "offsets": [f.offset for f in msg.fields], "itemsize": msg.point_step})
    return np.frombuffer(bytes(msg.data), dtype=dtype, count=msg.width * msg.height)


def marker_array(cuts: list[dict], frame_id: str = BASE, stamp_s: float = 0.0):
    """One sphere, one arrow (the organ axis) and one text label ``P.R.O`` per cut; ``cuts`` items have
    designation, point (3,), axis (3,), status (planned / executed / missed). Starts with DELETEALL."""
    from geometry_msgs.msg import Point
    from visualization_msgs.msg import Marker, MarkerArray

    out = MarkerArray()
    clear = Marker()
    clear.header.frame_id = frame_id
    clear.action = Marker.DELETEALL
    out.markers.append(clear)
    stamp = s_to_stamp(stamp_s)
    for k, cut in enumerate(cuts):
        p = np.asarray(cut["point"], float)
        axis = np.asarray(cut.get("axis", (0.0, 0.0, 1.0)), float)
        axis = axis / max(float(np.linalg.norm(axis)), 1e-9)
        r, g, b = STATUS_COLOURS.get(cut.get("status", "planned"), (0.6, 0.6, 0.6))
        for j, kind in enumerate((Marker.SPHERE, Marker.ARROW, Marker.TEXT_VIEW_FACING)):
            m = Marker()
            m.header.frame_id = frame_id
            m.header.stamp = stamp
            m.ns = "pruning_points"
            m.id = 3 * k + j
            m.type = kind
            m.action = Marker.ADD
            m.pose.orientation.w = 1.0
            m.color.r, m.color.g, m.color.b, m.color.a = r, g, b, 1.0
            if kind == Marker.SPHERE:
                m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in p)
                m.scale.x = m.scale.y = m.scale.z = 0.012
            elif kind == Marker.ARROW:
                m.points = [Point(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                            Point(x=float(p[0] + 0.04 * axis[0]), y=float(p[1] + 0.04 * axis[1]),
                                  z=float(p[2] + 0.04 * axis[2]))]
                m.scale.x, m.scale.y, m.scale.z = 0.003, 0.006, 0.008
            else:
                m.pose.position.x, m.pose.position.y, m.pose.position.z = float(p[0]), float(p[1]), float(p[2] + 0.02)
                m.scale.z = 0.015
                m.text = str(cut["designation"])
            out.markers.append(m)
    return out


LEVELS = ("ok", "warn", "error", "stale")  # diagnostic_msgs/DiagnosticStatus levels 0..3


def diagnostic_array(entries: list[tuple[str, str, str, dict]], stamp_s: float = 0.0):
    """A DiagnosticArray of (name, level ``LEVELS``, message, {key: value}) entries, hardware id ``vineprune``."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    out = DiagnosticArray()
    out.header.stamp = s_to_stamp(stamp_s)
    for name, level, message, values in entries:
        st = DiagnosticStatus()
        st.level = bytes([LEVELS.index(level)])
        st.name, st.message, st.hardware_id = name, message, "vineprune"
        st.values = [KeyValue(key=str(k), value=str(v)) for k, v in values.items()]
        out.status.append(st)
    return out


class MissionInterface:
    """The node's services and publishers. Set ``on_start`` etc. to callables returning (success, message).
    With ``ros_cfg`` (a ``Ros2Config``) the node declares its parameters (``hardware.ros2.parameters``)."""

    def __init__(self, runtime: RosRuntime, cfg: MissionNodeConfig | None = None, ros_cfg=None) -> None:
        from sensor_msgs.msg import PointCloud2
        from std_msgs.msg import String
        from std_srvs.srv import Trigger
        from visualization_msgs.msg import MarkerArray

        self.cfg = cfg or MissionNodeConfig()
        self.node = runtime.add_node(self.cfg.node_name, parameter_services=ros_cfg is not None)
        if ros_cfg is not None:  # ``ros2 param list / get /vineprune`` show what the mission runs with
            from hardware.ros2.parameters import declare_read_only

            declare_read_only(self.node, ros_cfg)
        self.on_start: Callable[[], tuple[bool, str]] = lambda: (False, "no mission")
        self.on_pause: Callable[[], tuple[bool, str]] = lambda: (False, "no mission")
        self.on_resume: Callable[[], tuple[bool, str]] = lambda: (False, "no mission")
        self.on_stop: Callable[[], tuple[bool, str]] = lambda: (False, "no mission")
        for name, attr in ((self.cfg.start_service, "on_start"), (self.cfg.pause_service, "on_pause"),
                           (self.cfg.resume_service, "on_resume"), (self.cfg.stop_service, "on_stop")):
            # (the cast: mypy cannot infer a lambda with a default argument)
            self.node.create_service(Trigger, name, cast("Callable[[Any, Any], Any]", lambda req, res, a=attr: self._call(a, res)))
        self._string = String
        self.markers = self.node.create_publisher(MarkerArray, self.cfg.markers_topic, qos(depth=1, latched=True))
        self.cloud = self.node.create_publisher(PointCloud2, self.cfg.cloud_topic, qos(depth=1, latched=True))
        self.snapshot = self.node.create_publisher(String, self.cfg.snapshot_topic, qos(depth=10))
        self.events = self.node.create_publisher(String, self.cfg.events_topic, qos(depth=200, latched=True))
        self.status = self.node.create_publisher(String, self.cfg.status_topic, qos(depth=1, latched=True))
        from diagnostic_msgs.msg import DiagnosticArray

        self.diagnostics = self.node.create_publisher(DiagnosticArray, self.cfg.diagnostics_topic, qos(depth=10))
        self.published = {"markers": 0, "cloud": 0, "snapshot": 0, "events": 0, "status": 0, "diagnostics": 0}
        # what the status timer publishes: () -> (status dict, [(name, level, message, {key: value})])
        self.status_source: Callable[[], tuple[dict, list[tuple[str, str, str, dict]]]] | None = None
        self._last_status: str | None = None
        self.node.create_timer(1.0 / self.cfg.status_hz, self.publish_status)

    def _call(self, attr: str, response):
        try:
            ok, message = getattr(self, attr)()
        except Exception as e:  # noqa: BLE001 - an operator request must always get an answer
            ok, message = False, f"error: {e}"
        response.success, response.message = bool(ok), str(message)
        return response

    def publish_status(self, force: bool = False) -> None:
        """The status (latched: a late subscriber gets the last one) and the diagnostics, from ``status_source``
        (the status timer calls this at ``status_hz``; the mission calls it with ``force`` when its state changes)."""
        if self.status_source is None:
            return
        status, diagnostics = self.status_source()
        text = json.dumps(status, sort_keys=True)
        if force and text == self._last_status:
            return
        self._last_status = text
        self.status.publish(self._string(data=text))
        self.published["status"] += 1
        self.diagnostics.publish(diagnostic_array(diagnostics, status.get("stamp_s", 0.0)))
        self.published["diagnostics"] += 1

    def wants_snapshot(self) -> bool:
        return self.snapshot.get_subscription_count() > 0

    def publish_snapshot(self, snapshot: dict) -> None:
        self.snapshot.publish(self._string(data=json.dumps(snapshot)))
        self.published["snapshot"] += 1

    def publish_event(self, event: dict) -> None:
        self.events.publish(self._string(data=json.dumps(event)))
        self.published["events"] += 1

    def publish_cuts(self, cuts: list[dict], stamp_s: float = 0.0) -> None:
        self.markers.publish(marker_array(cuts, self.cfg.frame_id, stamp_s))
        self.published["markers"] += 1

    def publish_cloud(self, points: np.ndarray, class_id: np.ndarray, instance: np.ndarray,
                      region: np.ndarray | None = None, stamp_s: float = 0.0) -> None:
        self.cloud.publish(cloud_message(points, class_id, instance, region, self.cfg.frame_id, stamp_s))
        self.published["cloud"] += 1
