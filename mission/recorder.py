"""Visual debugging in rerun: the tree, the 3D scene, the frames, the plans, live or replayed.

The recorder consumes the mission's events (the same ones the JSONL log holds), so a live recording and
``vineprune replay REPORT_DIR`` give the same picture. Entity paths:

| path | what |
|---|---|
| ``tree`` | the behaviour tree as a graph, each node coloured by its status at that tick, feedback as label |
| ``tree/log`` | step results, failures and recoveries as text |
| ``world/robot/links`` | the arm's link origins as a line strip (its motion over ``robot_time``) |
| ``world/robot/tcp`` | the blade centre |
| ``world/camera`` | the camera pose and pinhole, with ``rgb``, ``depth``, ``segmentation`` images |
| ``world/fused/by_class``, ``world/fused/by_instance`` | the fused cloud of the region being pruned |
| ``world/cuts`` | the pruning points as arrows across the organ, labelled ``P.R.C kind`` (again after a follow-up scan) |
| ``world/plan`` | the planned tool path of the last plan |
| ``world/regions`` | the detected pruning regions |
| ``truth/vine``, ``truth/expected_cuts`` | the simulator's ground truth (fake only), to compare |

Timelines: ``tick`` (tree ticks) and ``robot_time`` (seconds of robot time). Everything is in base_link
(the truth is transformed into it).
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import rerun as rr

from mission.report import EventLog, EventLogError, load_event_log
from perception.types import CLASS_COLOURS, CLASS_IDS, ORGAN_CLASSES

STATUS_COLOURS = {"SUCCESS": (60, 180, 75), "FAILURE": (230, 25, 75), "RUNNING": (255, 200, 0), "INVALID": (160, 160, 160)}
ANNOTATION = [(0, "background", (0, 0, 0))] + [(CLASS_IDS[c], c, CLASS_COLOURS[c]) for c in ORGAN_CLASSES]


def open_stream(sink: str, application: str = "vineprune") -> rr.RecordingStream:
    """``save:FILE.rrd``, ``spawn`` or ``connect:URL`` (rerun's gRPC URL, e.g. rerun+http://127.0.0.1:9876/proxy).
    ValueError (one line naming the sink) for a sink that cannot be opened: an unwritable file, a bad URL."""
    if not (sink.startswith(("save:", "connect:")) or sink == "spawn"):
        raise ValueError(f"--rerun: expected save:FILE.rrd, spawn or connect:URL, got {sink!r}")
    rec = rr.RecordingStream(application)
    try:
        if sink.startswith("save:"):
            path = Path(sink[5:])
            if not sink[5:] or path.is_dir():
                raise ValueError(f"--rerun {sink}: expected a file name after save:")
            above = next(a for a in path.absolute().parents if a.exists())
            if not above.is_dir():
                raise ValueError(f"--rerun {sink}: {above} is not a directory")
            path.parent.mkdir(parents=True, exist_ok=True)
            with open(path, "wb"):  # rerun reports a file it cannot create only when it writes
                pass
            rec.save(str(path))
        elif sink == "spawn":
            rec.spawn()
        else:
            rec.connect_grpc(sink[8:])
    except OSError as e:
        raise ValueError(f"--rerun {sink}: cannot write there: {e.strerror or e}") from None
    except RuntimeError as e:  # rerun's errors (a bad URL, no viewer to spawn)
        raise ValueError(f"--rerun {sink}: {str(e).splitlines()[0] if str(e) else type(e).__name__}") from None
    return rec


class RerunRecorder:
    """Turns mission events into rerun entities. ``arrays`` loads the bulky data an event refers to."""

    def __init__(self, stream: rr.RecordingStream, arrays=None) -> None:
        self.rec = stream
        self.arrays = arrays or (lambda ref: None)
        self.nodes: dict[str, dict] = {}
        self.edges: list[tuple[str, str]] = []
        self.status: dict[str, tuple[str, str]] = {}
        self.tick = 0
        self.rec.log("world/camera/segmentation", rr.AnnotationContext(ANNOTATION), static=True)
        self.rec.log("world/fused/by_class", rr.AnnotationContext(ANNOTATION), static=True)
        self.rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)

    def __call__(self, event: dict) -> None:
        kind = event.get("kind")
        self.rec.set_time("robot_time", duration=float(event.get("robot_time", 0.0)))
        self.rec.set_time("tick", sequence=self.tick)
        handler = getattr(self, f"_on_{kind}", None)
        if handler is not None:
            handler(event)
        elif kind in ("failure", "recovery", "step", "cut", "region_end", "mission_aborted", "operator"):
            text = ", ".join(f"{k}={v}" for k, v in event.items() if k not in ("seq", "kind", "wall_time", "robot_time"))
            level = "ERROR" if kind in ("failure", "mission_aborted") else "WARN" if kind == "recovery" else "INFO"
            self.rec.log("tree/log", rr.TextLog(f"{kind}: {text}", level=level))

    # ------------------------------------------------------------------ tree
    def _on_tree(self, e: dict) -> None:
        self.nodes = {n["id"]: n for n in e["nodes"]}
        self.edges = [tuple(x) for x in e["edges"]]
        self.status = {nid: ("INVALID", "") for nid in self.nodes}
        self._log_tree()

    def _on_tick(self, e: dict) -> None:
        self.tick = int(e["tick"])
        self.rec.set_time("tick", sequence=self.tick)
        status_changed = False
        for nid, st, msg in e.get("changed", []):
            status_changed = status_changed or self.status.get(nid, ("", ""))[0] != st
            self.status[nid] = (st, msg)
        if status_changed:  # feedback alone (e.g. "moving 40%") changes every tick: redraw on status changes
            self._log_tree()
        if e.get("blackboard"):
            self.rec.log("tree/blackboard", rr.TextLog("; ".join(f"{k} = {v}" for k, v in e["blackboard"].items())))
        q_links = e.get("links")
        if q_links:
            pts = np.asarray(q_links, float)
            self.rec.log("world/robot/links", rr.LineStrips3D([pts], colors=[(200, 200, 210)], radii=0.02))
            self.rec.log("world/robot/tcp", rr.Points3D(pts[-1:], colors=[(255, 0, 255)], radii=0.008))

    def _log_tree(self) -> None:
        if not self.nodes:
            return
        ids = list(self.nodes)
        labels = []
        colours = []
        for nid in ids:
            st, msg = self.status.get(nid, ("INVALID", ""))
            labels.append(self.nodes[nid]["name"] + (f"\n{msg}" if msg and st != "INVALID" else ""))
            colours.append(STATUS_COLOURS.get(st, STATUS_COLOURS["INVALID"]))
        self.rec.log("tree", rr.GraphNodes(ids, labels=labels, colors=colours),
                     rr.GraphEdges(self.edges, graph_type="directed"))

    # ------------------------------------------------------------------ scene
    def _on_frame(self, e: dict) -> None:
        K = np.asarray(e["K"], float)
        T = np.asarray(e["T_base_camera"], float)
        self.rec.log("world/camera", rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]))
        self.rec.log("world/camera", rr.Pinhole(image_from_camera=K, width=int(e["width"]), height=int(e["height"])))
        data = self.arrays(e["media"]) if e.get("media") else None
        if data is None:
            return
        self.rec.log("world/camera/rgb", rr.Image(data["rgb"]))
        self.rec.log("world/camera/depth", rr.DepthImage(data["depth_m"], meter=1.0))
        if "segmentation" in data:
            self.rec.log("world/camera/segmentation", rr.SegmentationImage(data["segmentation"]))

    def _on_fused(self, e: dict) -> None:
        data = self.arrays(e["media"]) if e.get("media") else None
        if data is None:
            return
        pts, cls, inst = data["points"], data["class_id"], data["instance"]
        self.rec.log("world/fused/by_class", rr.Points3D(pts, class_ids=cls, radii=0.0015))
        rng = np.random.default_rng(0)
        palette = rng.integers(40, 255, (max(int(inst.max(initial=0)) + 2, 1), 3))
        colours = np.where((inst >= 0)[:, None], palette[np.clip(inst, 0, None)], 90)
        self.rec.log("world/fused/by_instance", rr.Points3D(pts, colors=colours.astype(np.uint8), radii=0.0015))

    def _on_regions(self, e: dict) -> None:
        regs = e.get("regions", [])
        if regs:
            self.rec.log("world/regions", rr.Points3D([r["origin_m"] for r in regs], radii=0.012,
                                                      labels=[f"region {r['id']} ({r['class']})" for r in regs]))

    def _on_decision(self, e: dict) -> None:
        """The region's cuts as arrows (a second look's replace the first plan's; it goes to the log too)."""
        if e.get("second_look"):
            self.rec.log("tree/log", rr.TextLog(f"second_look: {e.get('decision', '')}, {len(e.get('cuts', []))} cuts",
                                                level="INFO"))
        cuts = e.get("cuts", [])
        if not cuts:
            self.rec.log("world/cuts", rr.Clear(recursive=False))
            return
        origins, vectors, labels = [], [], []
        for c in cuts:
            p = np.asarray(c["point_m"], float)
            a = np.asarray(c.get("axis", [0.0, 0.0, 1.0]), float)
            across = np.cross(a, [0.0, 0.0, 1.0]) if abs(a[2]) < 0.95 else np.cross(a, [1.0, 0.0, 0.0])
            across = across / np.linalg.norm(across) * 0.02
            origins.append(p - across)
            vectors.append(2 * across)
            labels.append(f"{c['designation']} {c['kind']}")
        self.rec.log("world/cuts", rr.Arrows3D(origins=origins, vectors=vectors, labels=labels, colors=[(255, 60, 60)]))

    def _on_follow_up(self, e: dict) -> None:
        """The cuts placed again after a follow-up scan replace the decision's; what changed goes to the log."""
        self._on_decision(e)
        self.rec.log("tree/log", rr.TextLog(f"follow_up: {e.get('what', '')}", level="INFO"))

    def _on_plan(self, e: dict) -> None:
        path = e.get("tool_path")
        if path:
            self.rec.log("world/plan", rr.LineStrips3D([path], colors=[(40, 140, 255)], radii=0.003,
                                                       labels=[e.get("planner", "")]))

    def _on_truth(self, e: dict) -> None:
        strips, colours = [], []
        for o in e.get("organs", []):
            strips.append(o["points"])
            colours.append(CLASS_COLOURS.get(o["class"], (200, 200, 200)))
        if strips:
            self.rec.log("truth/vine", rr.LineStrips3D(strips, colors=colours, radii=0.002), static=True)
        exp = e.get("expected_cuts", [])
        if exp:
            self.rec.log("truth/expected_cuts", rr.Points3D([c["point_m"] for c in exp], radii=0.006,
                                                             labels=[c.get("label", "") for c in exp],
                                                             colors=[(0, 255, 120)]), static=True)


def replay(report_dir: str | Path, sink: str) -> int:
    """Rebuild a recording from a report's JSONL event log (and its media, when kept); returns the events.

    The log is checked before the sink is opened (``load_event_log``: EventLogError names the first bad line);
    an event the recorder cannot draw (a field of the wrong shape, a broken media file) is named by its line too.
    ValueError for a sink that cannot be opened."""
    events = load_event_log(report_dir)
    log = EventLog(None)
    log.directory = Path(report_dir)
    stream = open_stream(sink)
    recorder = RerunRecorder(stream, log.load_arrays)
    try:
        for line, e in events:
            try:
                recorder(e)
            except (KeyError, IndexError, TypeError, ValueError, AttributeError, OSError, zipfile.BadZipFile) as err:
                raise EventLogError(f"{Path(report_dir) / 'events.jsonl'} line {line}: cannot replay the {e['kind']} "
                                    f"event ({type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''})"
                                    ) from None
    finally:
        stream.flush()
        stream.disconnect()
    return len(events)
