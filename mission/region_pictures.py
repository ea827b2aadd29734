"""A picture per pruning region in the mission report (``regions/P.R.png``), written as each region's work ends.

What an expert checks a pruning by (thesis Figs. 5.7-5.10): the region's camera frame nearest the centre of its scan
pattern, turned upright by quarter turns (a scan pose may hold the camera rolled), upscaled so that labels read,
with each planned cut a ring at its point and each executed cut a cross where the blades closed (the point the score
matches the referee's closes to), both labelled ``Plant.Region.Cut``; a caption strip below it with the region's
designation, status, decision, the cause when its pruning is incomplete, and every cut that could not be drawn where
it is (outside the image: marked at the border by an arrow; behind the camera: not drawn). A region never scanned
gets the caption alone.

``RegionPictures`` is an observer of ``MissionServices.region_ends``: the tree tells it of every region's end with the
region's record and scan frames (``behaviours.record.RegionEnd``), so it needs neither ``--report-media`` nor the
event log's arrays (which the rerun recorder consumes), and changes nothing the mission decides. It runs the same on
the fake and over ROS 2 (the same tree, the same frames). A picture costs 15-55 ms on the mission's thread (212- to
848-pixel frames on a loaded 2-core machine, most of it the PNG's encoding), in the tick that records the region's end:
on the fake that is no robot time; on the robot that tick is as much longer, the arm standing at its detect pose (or
where the region left it).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from behaviours.record import RegionEnd
from perception.types import RGBDFrame

log = logging.getLogger(__name__)

MIN_WIDTH_PX = 640  # the camera's image is upscaled by a whole factor to at least this width
PLANNED = (0, 235, 255)  # a planned cut's ring (cyan: far from the colours of wood and sky)
EXECUTED = (255, 40, 200)  # an executed cut's cross (magenta: as far)
RING_RADIUS_PX = 14
RING_WIDTH_PX = 3
CROSS_HALF_PX = 8  # half the diagonal cross's extent along x and y: inside the ring, which stays visible round it
BORDER_MARGIN_PX = 16  # a cut outside the image is marked this far inside its border
FONT_SIZE_PX = 16
LINE_PX = 21
PAD_PX = 6
CAPTION_BG = (28, 28, 28)
TEXT = (240, 240, 240)


@lru_cache(maxsize=1)
def _font() -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    return ImageFont.load_default(size=FONT_SIZE_PX)


def picture_scale(width: int) -> int:
    """The whole factor a ``width``-pixel image is upscaled by to be at least ``MIN_WIDTH_PX`` wide."""
    return max(1, math.ceil(MIN_WIDTH_PX / width))


def to_picture(uv: np.ndarray, scale: int) -> np.ndarray:
    """Camera pixel coordinates (pixel centres at integers) in the picture upscaled ``scale`` times."""
    return (np.asarray(uv, float) + 0.5) * scale - 0.5


@dataclass
class RegionPicture:
    """A drawn region: the image, the caption's lines as drawn, and where each mark was drawn (picture pixels; at the
    border for a cut outside the image), keyed ``"planned 1.3.1"`` / ``"executed 1.3.1"``; ``scale``: the camera
    image's upscaling (1 without a frame)."""

    image: Image.Image
    caption: list[str]
    marks: dict[str, tuple[float, float]] = field(default_factory=dict)
    scale: int = 1


def _side(uv: np.ndarray, width: int, height: int) -> str:
    u, v = float(uv[0]), float(uv[1])
    vert = "above" if v < -0.5 else "below" if v >= height - 0.5 else ""
    horiz = "left" if u < -0.5 else "right" if u >= width - 0.5 else ""
    return ", ".join(s for s in (vert, horiz) if s)


def _at_border(p: np.ndarray, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Where the ray from the picture's centre to ``p`` (outside it) meets the border less the margin, and the ray's
    unit direction."""
    c = np.array([size[0] / 2.0, size[1] / 2.0])
    d = p - c
    half = c - BORDER_MARGIN_PX
    t = min(half[k] / abs(d[k]) for k in (0, 1) if abs(d[k]) > 1e-9)
    return c + d * min(t, 1.0), d / max(float(np.linalg.norm(d)), 1e-9)


def _label(draw: ImageDraw.ImageDraw, xy: tuple[float, float], text: str, colour: tuple[int, int, int],
           size: tuple[int, int]) -> None:
    """``text`` in ``colour`` on a black box with its top left at ``xy``, kept inside the picture."""
    font = _font()
    x0, y0, x1, y1 = draw.textbbox((0, 0), text, font=font)
    w, h = x1 - x0 + 4, y1 - y0 + 4
    x = min(max(xy[0], 0.0), size[0] - w)
    y = min(max(xy[1], 0.0), size[1] - h)
    draw.rectangle((x, y, x + w, y + h), fill=(0, 0, 0))
    draw.text((x + 2 - x0, y + 2 - y0), text, fill=colour, font=font)


def _wrap(text: str, width_px: float) -> list[str]:
    """``text`` broken at spaces into lines no wider than ``width_px`` in the caption's font (a longer word stands on its
    own), the continuations indented."""
    font = _font()
    lines, line = [], ""
    for word in text.split(" "):
        trial = f"{line} {word}" if line else word
        if line.strip() and font.getlength(trial) > width_px:
            lines.append(line)
            line = f"  {word}"
        else:
            line = trial
    return [*lines, line]


def _mark(draw: ImageDraw.ImageDraw, kind: str, p: tuple[float, float], colour: tuple[int, int, int]) -> None:
    x, y = p
    if kind == "planned":
        r = RING_RADIUS_PX
        draw.ellipse((x - r, y - r, x + r, y + r), outline=colour, width=RING_WIDTH_PX)
    else:
        h = CROSS_HALF_PX
        draw.line((x - h, y - h, x + h, y + h), fill=colour, width=RING_WIDTH_PX)
        draw.line((x - h, y + h, x + h, y - h), fill=colour, width=RING_WIDTH_PX)


def _arrow(draw: ImageDraw.ImageDraw, tip: np.ndarray, direction: np.ndarray, colour: tuple[int, int, int]) -> None:
    """An arrowhead at ``tip`` pointing along ``direction`` (toward the cut beyond the border)."""
    n = np.array([-direction[1], direction[0]])
    base = tip - 20.0 * direction
    pts = [tuple(tip), tuple(base + 9.0 * n), tuple(base - 9.0 * n)]
    draw.polygon([(float(a), float(b)) for a, b in pts], fill=colour, outline=(0, 0, 0))


def quarter_turns(frame: RGBDFrame) -> int:
    """How many quarter turns counter-clockwise bring the frame's image upright: the world's up (``base_link`` z) as
    near the picture's up as whole turns allow. A scan pose may hold the camera rolled (the IK's wrist); the picture
    is turned back, so that the wood an operator compares stands as it grows."""
    up = frame.T_base_camera[:3, :3].T @ np.array([0.0, 0.0, 1.0])  # in the camera frame: x right, y down
    d = np.array([up[0], up[1]])
    best, turns = -np.inf, 0
    for k in range(4):
        if -d[1] > best + 1e-9:  # the picture's up is -v
            best, turns = -d[1], k
        d = np.array([d[1], -d[0]])  # a pixel offset (du, dv) after one counter-clockwise turn
    return turns


def _turn(uv: np.ndarray, width: int, height: int, turns: int) -> np.ndarray:
    """Pixel coordinates of a ``width`` x ``height`` image after ``turns`` counter-clockwise quarter turns
    (``np.rot90``'s)."""
    uv = np.asarray(uv, float).reshape(-1, 2).copy()
    for _ in range(turns % 4):
        uv = np.column_stack([uv[:, 1], width - 1.0 - uv[:, 0]])
        width, height = height, width
    return uv


def _camera_view(frame: RGBDFrame, planned: Sequence[tuple[str, np.ndarray]],
                 executed: Sequence[tuple[str, np.ndarray]]) -> tuple[Image.Image, dict[str, tuple[float, float]], list[str]]:
    """The frame's colour image turned upright (``quarter_turns``) and upscaled, with the cuts marked, where each mark
    went, and a note for each cut outside the image or behind the camera. The labels go first, the marks over them:
    where a cut is never hides."""
    K = frame.intrinsics
    turns = quarter_turns(frame)
    rgb = np.ascontiguousarray(np.rot90(frame.rgb, turns))
    height, width = rgb.shape[:2]
    scale = picture_scale(width)
    top = Image.fromarray(rgb).resize((width * scale, height * scale), Image.Resampling.NEAREST)
    draw = ImageDraw.Draw(top)
    marks: dict[str, tuple[float, float]] = {}
    notes: list[str] = []
    shapes: list[tuple[str, np.ndarray, np.ndarray | None, tuple[int, int, int]]] = []
    for kind, cuts, colour in (("planned", planned, PLANNED), ("executed", executed, EXECUTED)):
        if not cuts:
            continue
        uv, front = frame.project(np.array([p for _, p in cuts], float))
        uv = _turn(uv, K.width, K.height, turns)
        with np.errstate(invalid="ignore"):
            inside = np.all((uv >= -0.5) & (uv < np.array([width, height]) - 0.5), axis=1)
        for (designation, _), q, f, ok in zip(cuts, uv, front, inside, strict=True):
            if not f:
                notes.append(f"{designation} {kind}: behind the camera, not drawn")
                continue
            p, d = to_picture(q, scale), None
            if not ok:
                p, d = _at_border(p, top.size)
                notes.append(f"{designation} {kind}: outside the image ({_side(q, width, height)}), marked at its "
                             "border")
            marks[f"{kind} {designation}"] = (float(p[0]), float(p[1]))
            shapes.append((kind, p, d, colour))
            off = RING_RADIUS_PX + 2
            at = (p[0] + off, p[1] - off - LINE_PX + 4) if kind == "planned" else (p[0] + off, p[1] + off - 4)
            _label(draw, at, designation, colour, top.size)
    for kind, p, d, colour in shapes:
        if d is None:
            _mark(draw, kind, (float(p[0]), float(p[1])), colour)
        else:
            _arrow(draw, p, d, colour)
    return top, marks, notes


def draw_region(frame: RGBDFrame | None, lines: Sequence[str], planned: Sequence[tuple[str, np.ndarray]] = (),
                executed: Sequence[tuple[str, np.ndarray]] = ()) -> RegionPicture:
    """The picture of a region: ``frame``'s colour image upright and upscaled (``quarter_turns``, ``picture_scale``)
    with a ring at each ``planned`` cut and a cross at each ``executed`` one (``(designation, point in base_link)``),
    each labelled, over a caption strip of ``lines`` and, after them, a line for each cut outside the image (marked
    by an arrow at the border) or behind the camera (not drawn: the pinhole would mirror it into the image), then the
    legend. Without a frame, the
    caption alone (``MIN_WIDTH_PX`` wide)."""
    caption = list(lines)
    marks: dict[str, tuple[float, float]] = {}
    top: Image.Image | None = None
    if frame is not None:
        top, marks, notes = _camera_view(frame, planned, executed)
        caption += notes
    width = top.width if top is not None else MIN_WIDTH_PX
    font = _font()
    wrapped = [w for line in caption for w in _wrap(line, width - 2 * PAD_PX)]
    height = 2 * PAD_PX + LINE_PX * (len(wrapped) + (top is not None))
    image = Image.new("RGB", (width, (top.height if top is not None else 0) + height), CAPTION_BG)
    y = PAD_PX
    if top is not None:
        image.paste(top, (0, 0))
        y += top.height
    draw = ImageDraw.Draw(image)
    for line in wrapped:
        draw.text((PAD_PX, y), line, fill=TEXT, font=font)
        y += LINE_PX
    if top is not None:  # the legend
        x = PAD_PX
        for text, colour in (("ring: planned cut", PLANNED), ("   cross: executed cut (where the blades closed)", EXECUTED)):
            draw.text((x, y), text, fill=colour, font=font)
            x += int(font.getlength(text))
    scale = 1 if frame is None else picture_scale(frame.rgb.shape[0 if quarter_turns(frame) % 2 else 1])
    return RegionPicture(image, caption, marks, scale)


def central_frame(frames: Sequence[RGBDFrame], target: np.ndarray | None) -> RGBDFrame | None:
    """The frame nearest the centre of the scan pattern: the one whose optical axis points closest to ``target`` (the
    pattern's centre, base_link), the first of equals; the middle one without a target; None without frames."""
    if not frames:
        return None
    if target is None:
        return frames[len(frames) // 2]

    def off_axis(f: RGBDFrame) -> float:
        ray = np.asarray(target, float) - f.T_base_camera[:3, 3]
        return -float(ray @ f.T_base_camera[:3, 2]) / max(float(np.linalg.norm(ray)), 1e-9)  # -cos of the angle

    return min(frames, key=off_axis)


def region_picture(end: RegionEnd, plant: int = 1) -> RegionPicture:
    """The picture of an ended region from its record: every cut of its plan as planned (a ring at its point), the
    executed ones also where the blades closed (a cross at ``closes_at``), the caption from its status, decision and
    ``RegionRecord.unfinished``."""
    rec = end.region
    frame = central_frame(end.frames, end.target)
    done = [c for c in rec.cuts if c.status == "executed"]
    missed = [c for c in rec.cuts if c.status != "executed"]
    lines = [f"region {plant}.{rec.id} ({rec.class_name})   status: {rec.status}   decision: {rec.decision or '-'}",
             f"cuts planned {len(rec.cuts)}: {', '.join(c.designation for c in rec.cuts) or '-'}   "
             f"executed {len(done)}: {', '.join(c.designation for c in done) or '-'}"
             + (f"   not executed {len(missed)}: {', '.join(f'{c.designation} ({c.status})' for c in missed)}"
                if missed else "")]
    cause = rec.unfinished()
    if cause is not None:
        lines.append(f"incomplete: {cause}")
    if end.note:
        lines.append(end.note)
    if frame is None:
        lines.append("no camera frame: the region was never scanned")
    planned = [(c.designation, c.cut.point) for c in rec.cuts]
    executed = [(c.designation, c.cut.closes_at if c.cut.closes_at is not None else c.cut.point) for c in done]
    return draw_region(frame, lines, planned, executed)


class RegionPictures:
    """Writes ``directory/P.R.png`` for every region whose end it is told of (``MissionServices.region_ends``), at
    once (a killed mission keeps those of the regions already ended); a region ended again is drawn again. A picture
    that cannot be drawn or written is logged and skipped: the report's pictures never stop a mission. ``seconds``:
    the time spent drawing and writing, all regions together."""

    def __init__(self, directory: str | Path, plant: int = 1) -> None:
        self.directory = Path(directory)
        self.plant = plant
        self.written: dict[int, Path] = {}
        self.seconds = 0.0

    def __call__(self, end: RegionEnd) -> None:
        t = time.perf_counter()
        path = self.directory / f"{self.plant}.{end.region.id}.png"
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
            tmp = path.with_name(f".{path.name}.tmp")  # a kill while writing leaves no torn picture
            region_picture(end, self.plant).image.save(tmp, format="PNG", compress_level=1)
            tmp.replace(path)
            self.written[end.region.id] = path
        except Exception as e:  # a picture is the report's, never the mission's: a disk or drawing error is logged
            log.warning("region picture %s not written: %s: %s", path, type(e).__name__, e)
        finally:
            self.seconds += time.perf_counter() - t
