"""The report's picture per region (``regions/P.R.png``): drawn on a synthetic frame, and written by a mission as each
region's work ends."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image
from scipy.spatial.transform import Rotation

from behaviours.record import CutRecord, RegionEnd, RegionRecord
from core.cut import Cut
from mission.region_pictures import (
    EXECUTED,
    MIN_WIDTH_PX,
    PLANNED,
    RING_RADIUS_PX,
    central_frame,
    draw_region,
    quarter_turns,
    region_picture,
)
from mission.sim_mission import build_sim_mission
from mission.summary import build_summary
from perception.types import CameraIntrinsics, RGBDFrame
from tests.mission_helpers import simple_rules, small_config

GREY = 90


def _is(image: Image.Image, xy: tuple[float, float], colour: tuple[int, int, int], tol: int = 40) -> bool:
    px = image.getpixel((int(round(xy[0])), int(round(xy[1]))))
    assert isinstance(px, tuple)
    return all(abs(int(a) - b) <= tol for a, b in zip(px[:3], colour, strict=True))


def _ring_at(image: Image.Image, centre: tuple[float, float]) -> int:
    """How many of the four compass points on the ring's radius round ``centre`` show the ring's colour."""
    r = RING_RADIUS_PX - 1
    x, y = centre
    return sum(_is(image, (x + dx, y + dy), PLANNED) for dx, dy in ((r, 0), (-r, 0), (0, r), (0, -r)))


def _turned(frame: RGBDFrame) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where a camera pixel (u, v) goes in the picture's unscaled, upright image, as ``o + u * du + v * dv``: read off
    ``np.rot90`` of a grid of pixel indices, turned as many times as the code under test turns the frame."""
    h, w = frame.rgb.shape[:2]
    uu, vv = np.meshgrid(np.arange(w), np.arange(h))
    k = quarter_turns(frame)
    ru, rv = np.rot90(uu, k), np.rot90(vv, k)

    def at(a: int, b: int) -> np.ndarray:
        row, col = np.argwhere((ru == a) & (rv == b))[0]
        return np.array([col, row], float)

    o = at(0, 0)
    return o, at(1, 0) - o, at(0, 1) - o


def _pixel(frame: RGBDFrame, point_base, scale: int) -> tuple[float, float]:
    """The point's pixel in the picture, by the pinhole written out here (not the code under test's), in the image
    turned upright."""
    T = frame.T_base_camera
    x, y, z = np.linalg.inv(T)[:3] @ np.append(np.asarray(point_base, float), 1.0)
    K = frame.intrinsics
    u, v = K.fx * x / z + K.cx, K.fy * y / z + K.cy
    o, du, dv = _turned(frame)
    q = o + u * du + v * dv
    return (q[0] + 0.5) * scale - 0.5, (q[1] + 0.5) * scale - 0.5


def test_a_cut_in_front_of_the_camera_is_drawn_at_its_pixel_and_one_behind_or_outside_is_told() -> None:
    K = CameraIntrinsics(212, 120, 100.0, 110.0, 105.5, 59.5)
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", [-0.3, -0.2, 0.9]).as_matrix()  # upright: the image's down points down
    T[:3, 3] = [0.4, -0.1, 0.6]
    frame = RGBDFrame(np.full((120, 212, 3), GREY, np.uint8), np.zeros((120, 212), np.float32), K, T, 0.0)

    def base(p_camera) -> np.ndarray:
        return (T @ np.append(p_camera, 1.0))[:3]

    front, outside, behind = base([0.05, -0.03, 0.5]), base([0.6, 0.0, 0.5]), base([0.05, -0.03, -0.5])
    pic = draw_region(frame, ["region 1.4 (spur)"], [("1.4.1", front), ("1.4.2", outside), ("1.4.3", behind)],
                      [("1.4.1", front)])
    # 212 px upscaled 4 times (at least 640 wide); u = 100 * 0.05 / 0.5 + 105.5, v = 110 * -0.03 / 0.5 + 59.5
    assert pic.scale == 4 and pic.image.size[0] == 848 and pic.image.size[1] > 480
    expected = ((115.5 + 0.5) * 4 - 0.5, (52.9 + 0.5) * 4 - 0.5)
    assert np.allclose(pic.marks["planned 1.4.1"], expected) and np.allclose(pic.marks["executed 1.4.1"], expected)
    assert _ring_at(pic.image, expected) == 4
    assert _is(pic.image, expected, EXECUTED)  # the cross at its centre, inside the ring
    # behind the camera: told, not drawn where the pinhole would mirror it (u 95.5, v 66.1: inside the image)
    assert "planned 1.4.3" not in pic.marks
    assert "1.4.3 planned: behind the camera, not drawn" in pic.caption
    mirrored = ((95.5 + 0.5) * 4 - 0.5, (66.1 + 0.5) * 4 - 0.5)
    assert _ring_at(pic.image, mirrored) == 0 and _is(pic.image, mirrored, (GREY, GREY, GREY), tol=0)
    # outside (u = 225.5 > 211.5): told, and an arrow at the right border pointing to it, no ring anywhere else
    assert "1.4.2 planned: outside the image (right), marked at its border" in pic.caption
    x, y = pic.marks["planned 1.4.2"]
    assert 848 - 40 < x < 848 and 0 < y < 480
    assert _is(pic.image, (x - 6, y), PLANNED)  # inside the arrowhead, behind its tip
    ring_pixels = np.all(np.abs(np.asarray(pic.image)[:480].astype(int) - PLANNED) <= 40, axis=-1)
    ys, xs = np.nonzero(ring_pixels)
    near = (np.hypot(xs - expected[0], ys - expected[1]) <= RING_RADIUS_PX + 1) | (np.hypot(xs - x, ys - y) <= 25)
    labels = (ys < expected[1]) & (xs > expected[0])  # the planned cut's label, above right of its ring
    assert np.all(near | labels | (ys < y)), "ring colour drawn away from the marks"


def test_a_region_never_scanned_gets_its_caption_alone() -> None:
    rec = RegionRecord(7, "cane", np.array([0.9, 0.3, 0.4]), status="unreachable", reason="0.95 m from the base")
    pic = region_picture(RegionEnd(rec), plant=2)
    assert pic.image.size[0] == MIN_WIDTH_PX and pic.image.size[1] < 200 and not pic.marks
    assert pic.caption[0].startswith("region 2.7 (cane)   status: unreachable")
    assert "incomplete: region unreachable: 0.95 m from the base" in pic.caption
    assert "no camera frame: the region was never scanned" in pic.caption


def test_a_missed_cut_is_a_ring_and_its_cause_is_in_the_caption() -> None:
    K = CameraIntrinsics(212, 120, 100.0, 100.0, 105.5, 59.5)
    frame = RGBDFrame(np.full((120, 212, 3), GREY, np.uint8), np.zeros((120, 212), np.float32), K, np.eye(4), 0.0)
    far = RGBDFrame(frame.rgb, frame.depth_m, K, np.eye(4), 1.0)
    far.T_base_camera[:3, :3] = Rotation.from_euler("y", 0.4).as_matrix()  # looks away from the target
    done = CutRecord(Cut(np.array([0.0, 0.0, 0.5]), np.array([0.0, 1.0, 0.0]), "1.5.1", kind="spur", organ_class="cane",
                         closes_at=np.array([0.01, 0.0, 0.5])), status="executed")
    missed = CutRecord(Cut(np.array([0.05, 0.05, 0.5]), np.array([0.0, 1.0, 0.0]), "1.5.2", kind="spur", organ_class="arm"),
                       status="missed", reason="plan_failed:collision: no collision-free pose for cut 1.5.2")
    rec = RegionRecord(5, "arm", np.zeros(3), status="done", decision="replacement cut", cuts=[done, missed])
    pic = region_picture(RegionEnd(rec, np.array([0.0, 0.0, 0.5]), (far, frame)))
    assert central_frame((far, frame), np.array([0.0, 0.0, 0.5])) is frame
    assert "incomplete: 1.5.2 missed: plan_failed:collision: no collision-free pose for cut 1.5.2" in pic.caption
    assert set(pic.marks) == {"planned 1.5.1", "planned 1.5.2", "executed 1.5.1"}
    assert _ring_at(pic.image, _pixel(frame, missed.cut.point, pic.scale)) == 4
    assert _is(pic.image, _pixel(frame, done.cut.closes_at, pic.scale), EXECUTED)  # where the blades closed


def _mission(tmp_path: Path, faults: list[str] | None = None):
    """A small mission with a report, and each region's end as the pictures were told of it, with whether its picture
    was on disk by then."""
    runner, sim, log = build_sim_mission(small_config(), faults=faults, rules=simple_rules, report_dir=tmp_path)
    ends: list[tuple[RegionEnd, bool]] = []
    runner.services.region_ends.add(
        lambda end: ends.append((end, (tmp_path / "regions" / f"1.{end.region.id}.png").is_file())))
    result = runner.run()
    log.close()
    return result, sim, ends


def test_a_mission_writes_each_regions_picture_as_it_ends(tmp_path: Path) -> None:
    result, sim, ends = _mission(tmp_path)
    assert result.outcome == "completed", result.reason
    summary = build_summary(result, sim)
    assert summary["regions"] and summary["cuts_executed"] >= 1
    assert sorted(e.region.id for e, _ in ends) == sorted(r["id"] for r in summary["regions"])
    assert all(on_disk for _, on_disk in ends)  # written as the region ended, not at the mission's end
    by_id = {e.region.id: e for e, _ in ends}
    for r in summary["regions"]:
        image = Image.open(tmp_path / "regions" / f"1.{r['id']}.png")
        image.load()
        end = by_id[r["id"]]
        frame = central_frame(end.frames, end.target)
        assert frame is not None, r
        # 424 x 240 px frames, upright, upscaled by a whole factor to at least 640 px wide, the caption below
        wide = 424 if quarter_turns(frame) % 2 == 0 else 240
        scale = -(-MIN_WIDTH_PX // wide)
        assert image.size[0] == wide * scale and image.size[1] > 640 * 240 // 424, (image.size, wide)
        for c in r["cuts"]:
            assert _ring_at(image, _pixel(frame, c["point_m"], scale)) >= 3, c
            if c["status"] == "executed":
                assert _is(image, _pixel(frame, c["closes_at_m"], scale), EXECUTED), c
    # the pictures change nothing: the same mission without a report
    runner, sim2, log = build_sim_mission(small_config(), rules=simple_rules)
    plain = runner.run()
    again = build_summary(plain, sim2)
    assert plain.robot_time_s == result.robot_time_s
    assert [(r["id"], r["status"], r["decision"], [c["point_m"] for c in r["cuts"]]) for r in again["regions"]] == [
        (r["id"], r["status"], r["decision"], [c["point_m"] for c in r["cuts"]]) for r in summary["regions"]]


def test_a_mission_that_ends_early_still_pictures_every_region(tmp_path: Path) -> None:
    result, sim, ends = _mission(tmp_path, faults=["estop@cut=1"])
    assert result.outcome == "aborted"
    summary = build_summary(result, sim)
    assert len(summary["regions"]) >= 2
    first, *rest = summary["regions"]
    notes = {e.region.id: e.note for e, _ in ends}
    assert notes[first["id"]] == "the mission ended (aborted) during this region"
    assert all(notes[r["id"]] == "not reached: the mission ended (aborted)" for r in rest)
    with Image.open(tmp_path / "regions" / f"1.{first['id']}.png") as image:
        assert image.size[0] == 848  # the region it was in, with its scan frame
    for r in rest:
        with Image.open(tmp_path / "regions" / f"1.{r['id']}.png") as image:
            assert image.size[0] == MIN_WIDTH_PX  # never scanned: the caption alone


def test_a_frame_taken_rolled_is_turned_upright_with_its_marks() -> None:
    K = CameraIntrinsics(212, 120, 100.0, 100.0, 105.5, 59.5)
    rgb = np.full((120, 212, 3), GREY, np.uint8)
    rgb[:10, :10] = (255, 0, 0)  # the camera image's top left corner
    high, low = np.array([0.5, 0.0, 0.05]), np.array([0.5, 0.0, -0.05])
    # looking along +x of base_link: the image's down (camera y) pointing up (+z), rolled half round; then the image's
    # right (camera x) pointing up, rolled a quarter
    for y_axis, x_axis, turns, corner in (([0.0, 0.0, 1.0], [0.0, 1.0, 0.0], 2, "bottom right"),
                                          ([0.0, -1.0, 0.0], [0.0, 0.0, 1.0], 1, "bottom left")):
        T = np.eye(4)
        T[:3, :3] = np.column_stack([x_axis, y_axis, np.cross(x_axis, y_axis)])
        assert np.allclose(T[:3, 2], [1.0, 0.0, 0.0])
        frame = RGBDFrame(rgb, np.zeros((120, 212), np.float32), K, T, 0.0)
        assert quarter_turns(frame) == turns
        pic = draw_region(frame, ["region 1.1 (cane)"], [("1.1.1", high), ("1.1.2", low)])
        (hx, hy), (lx, ly) = pic.marks["planned 1.1.1"], pic.marks["planned 1.1.2"]
        assert hy < ly - 50 and abs(hx - lx) < 1.0  # what is higher stands higher, straight above
        w, h = (212, 120) if turns % 2 == 0 else (120, 212)
        w, h = w * pic.scale, h * pic.scale
        assert pic.image.size[0] == w
        x = w - 5 if corner == "bottom right" else 5
        assert _is(pic.image, (x, h - 5), (255, 0, 0), tol=0), corner  # the camera's top left, turned with it
        assert _ring_at(pic.image, pic.marks["planned 1.1.1"]) == 4
        assert np.allclose(pic.marks["planned 1.1.1"], _pixel(frame, high, pic.scale))


def test_a_picture_that_cannot_be_drawn_is_logged_and_the_mission_goes_on(tmp_path: Path, caplog, monkeypatch) -> None:
    import mission.region_pictures as pictures_module

    rec = RegionRecord(2, "spur", np.zeros(3), status="done", decision="spur cut")
    pictures = pictures_module.RegionPictures(tmp_path / "regions")

    def broken(end, plant=1):
        raise ValueError("a drawing bug")

    with monkeypatch.context() as m:
        m.setattr(pictures_module, "region_picture", broken)
        pictures(RegionEnd(rec))  # returns: nothing raised into the tree
    assert 2 not in pictures.written and not (tmp_path / "regions" / "1.2.png").exists()
    assert "region picture" in caplog.text and "ValueError: a drawing bug" in caplog.text
    pictures(RegionEnd(rec))  # the next picture is written as before
    assert (tmp_path / "regions" / "1.2.png").is_file()
