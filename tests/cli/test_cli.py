from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
from PIL import Image
from typer.testing import CliRunner

from cli.main import app

runner = CliRunner()
EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "vines" / "two_regions.yaml"


def test_version_and_help() -> None:
    r = runner.invoke(app, ["--version"])
    assert r.exit_code == 0 and r.output.startswith("vineprune ")
    r = runner.invoke(app, ["--help"])
    assert r.exit_code == 0
    for cmd in ("mission", "sim", "dataset", "bench", "config"):
        assert cmd in r.output


def test_sim_render_writes_frames_and_truth(tmp_path: Path) -> None:
    r = runner.invoke(app, ["sim", "render", "--vine", str(EXAMPLE), "--region", "0", "--out", str(tmp_path)])
    assert r.exit_code == 0, r.output
    depth = np.asarray(Image.open(tmp_path / "depth.png"))
    assert depth.dtype == np.uint16 and depth.shape == (480, 848)
    assert 200 < np.median(depth[depth > 0]) < 1500  # millimetres
    inst = np.asarray(Image.open(tmp_path / "instance.png"))
    truth = json.loads((tmp_path / "truth.json").read_text())
    assert set(truth["visible_organs"]) == set(int(i) for i in np.unique(inst) if i)
    assert truth["regions"][0]["basal_cane"] == 3
    assert np.asarray(Image.open(tmp_path / "color.png")).shape == (480, 848, 3)


def test_sim_render_procedural_seed(tmp_path: Path) -> None:
    r = runner.invoke(app, ["sim", "render", "--seed", "4", "--out", str(tmp_path), "--no-noise"])
    assert r.exit_code == 0, r.output
    assert json.loads((tmp_path / "truth.json").read_text())["name"] == "procedural-4"


def test_dataset_synth_is_a_coco_dataset(tmp_path: Path) -> None:
    from pycocotools.coco import COCO

    r = runner.invoke(app, ["dataset", "synth", "--n", "3", "--seed", "2", "--out", str(tmp_path)])
    assert r.exit_code == 0, r.output
    coco = COCO(str(tmp_path / "annotations.json"))
    assert sorted(c["name"] for c in coco.loadCats(coco.getCatIds())) == sorted(
        ["cordon", "arm", "spur", "cane", "node"])
    assert len(coco.getImgIds()) == 3
    ann = coco.loadAnns(coco.getAnnIds(imgIds=[1]))
    assert ann, "the first view sees organs"
    m = coco.annToMask(ann[0])
    assert m.sum() == ann[0]["area"]
    img = coco.loadImgs([1])[0]
    assert (tmp_path / img["file_name"]).is_file() and (tmp_path / img["depth_file"]).is_file()


def test_mission_on_the_fake_writes_a_report(tmp_path: Path) -> None:
    cfg = tmp_path / "small.yaml"
    cfg.write_text("sim:\n  camera: {width: 424, height: 240}\n  procedural: {regions_per_side: [2, 3]}\n"
                   "mission:\n  detect_yaw_offsets_rad: [0.0]\n  detect_tilts_rad: []\n")
    r = runner.invoke(app, ["mission", "--seed", "3", "--report", str(tmp_path / "rep"), "--no-live", "--config", str(cfg)])
    assert r.exit_code == 0, r.output
    summary = json.loads((tmp_path / "rep" / "summary.json").read_text())
    assert summary["outcome"] == "completed" and summary["collisions"] == 0 and summary["limit_violations"] == 0
    events = [json.loads(x) for x in (tmp_path / "rep" / "events.jsonl").read_text().splitlines()]
    assert events[0]["kind"] == "mission_start" and events[-1]["kind"] == "mission_end"
    assert any(e["kind"] == "regions" for e in events)


def test_bad_inputs_exit_2_with_a_named_reason(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("sim:\n  camera:\n    hfov_deg: 500\n")
    r = runner.invoke(app, ["mission", "--config", str(bad)])
    assert r.exit_code == 2 and "sim.camera.hfov_deg" in r.output
    r = runner.invoke(app, ["mission", "--fault", "shears_jam@p=7"])
    assert r.exit_code == 2 and "p must be in" in r.output
    vine = tmp_path / "v.yaml"
    vine.write_text("organs:\n  - {id: 1, class: trunk, points: [[0,0,0],[0,0,1]], radius_mm: 20}\n")
    r = runner.invoke(app, ["sim", "render", "--vine", str(vine), "--out", str(tmp_path / "o")])
    assert r.exit_code == 2 and "organs[0].class" in r.output
    r = runner.invoke(app, ["config", "check", str(bad)])
    assert r.exit_code == 2


def test_eval_rules_prints_the_categories_and_checks_its_options(tmp_path: Path) -> None:
    rec = tmp_path / "regions.jsonl"
    r = runner.invoke(app, ["eval", "rules", "--vines", "1", "--seed", "0", "--noise", "perfect", "--workers", "1", "--json",
                            "--records", str(rec)])
    assert r.exit_code == 0, r.output
    res = json.loads(r.output)
    lines = [json.loads(x) for x in rec.read_text().splitlines()]
    assert len(lines) == res["regions"] and sum(x["category"] == "correct_cut" for x in lines) == res["counts"]["correct_cut"]
    assert {x["vine"] for x in lines} == {0} and all(x["expected"] in res["expected_decisions"] for x in lines)
    assert res["regions"] >= 3 and sum(res["counts"].values()) == res["regions"]
    assert set(res["counts"]) == {"correct_cut", "incorrect_length", "incorrect_cane", "incorrect_case", "incomplete_pruning"}
    assert 0.0 <= res["correct_rate"] <= 1.0 and res["thickness_mae_mm"] is not None and res["noise"] == "perfect"
    for bad, name in ((["--noise", "blurry"], "--noise"), (["--vines", "0"], "--vines"), (["--workers", "0"], "--workers"),
                      (["--records", str(tmp_path / "no" / "r.jsonl")], "--records"), (["--seeds", "6-2"], "--seeds"),
                      (["--seeds", "two"], "--seeds"), (["--seed", "1", "--seeds", "2-6"], "--seed and --seeds")):
        r = runner.invoke(app, ["eval", "rules", *bad])
        assert r.exit_code == 2 and name in r.output


def test_console_script_runs() -> None:
    exe = Path(sys.executable).with_name("vineprune")
    out = subprocess.run([str(exe), "--version"], capture_output=True, text=True, check=True)
    assert out.stdout.startswith("vineprune")
