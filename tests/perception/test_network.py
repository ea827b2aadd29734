"""The organ network (issue 35): training lowers the loss, checkpoints load and segment, bad ones are refused by
name, the COCO reader and the organ-level scoring, and a mission segmented by the network runs to its end."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from cli.main import app
from perception.network.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from perception.network.coco import CocoError, CocoOrgans, decode_mask, read_coco
from perception.network.evaluation import evaluate, match_organs
from perception.network.model import ModelSpec, build_model
from perception.network.segmenter import NetworkSegmenter
from perception.network.training import TrainOptions, train
from perception.segmenter import check_instances
from perception.types import ORGAN_CLASSES, CameraIntrinsics, RGBDFrame
from sim_hw.config import SimConfig
from sim_hw.dataset import synth_dataset

TINY = ModelSpec(min_size=96, max_size=160)


@pytest.fixture(scope="module")
def tiny_set(tmp_path_factory):
    """Four randomised 212x120 renders of two vines, as ``vineprune dataset synth`` writes them."""
    sim = SimConfig()
    sim.camera.width, sim.camera.height = 212, 120
    out = tmp_path_factory.mktemp("coco")
    synth_dataset(out, 4, seed=3, sim=sim, views_per_vine=2)
    return out


pytestmark = pytest.mark.xdist_group("network")  # one worker trains the tiny network once for the module


@pytest.fixture(scope="module")
def trained(tiny_set, tmp_path_factory):
    """A checkpoint of 12 steps on the tiny set, the loss of every step, and a copy of the checkpoint of step 6."""
    torch.set_num_threads(1)
    out = tmp_path_factory.mktemp("model") / "tiny.pt"
    at_6 = out.with_name("tiny-6.pt")
    losses: list[float] = []

    def progress(step: int, total: int, loss: dict) -> None:
        losses.append(loss["loss"])
        if step == 7:  # the checkpoint on disk is step 6's
            shutil.copyfile(out, at_6)

    train(tiny_set, out, TINY, TrainOptions(steps=12, batch_size=2, lr=5e-4, warmup_steps=0, save_every=6, seed=0),
          progress=progress)
    return out, losses, at_6


def test_a_few_training_steps_lower_the_loss(trained):
    losses = trained[1]
    assert len(losses) == 12
    assert np.mean(losses[-3:]) < 0.8 * np.mean(losses[:3]), losses


def test_an_interrupted_training_saves_its_step(tiny_set, tmp_path):
    def ctrl_c(step: int, total: int, loss: dict) -> None:
        raise KeyboardInterrupt

    part = tmp_path / "part.pt"
    with pytest.raises(KeyboardInterrupt):
        train(tiny_set, part, TINY, TrainOptions(steps=12, batch_size=1, save_every=6), progress=ctrl_c)
    state = load_checkpoint(part).state
    assert state["step"] == 1 and state["options"]["steps"] == 12 and "optimizer" in state


def test_a_resumed_training_trains_the_same_network(tiny_set, trained, tmp_path):
    """The checkpoint of step 6 resumed to step 12 has the weights of the 12 steps run straight (``trained``)."""
    path, _, at_6 = trained
    part = tmp_path / "part.pt"
    shutil.copyfile(at_6, part)
    assert load_checkpoint(part).state["step"] == 6
    options = TrainOptions(steps=12, batch_size=2, lr=5e-4, warmup_steps=0, save_every=6, seed=0)
    steps: list[int] = []
    other = TrainOptions(steps=12, batch_size=8, lr=1.0, seed=5)  # a resume keeps the checkpoint's own options
    train(tiny_set, part, ModelSpec(), other, resume=True, progress=lambda step, total, loss: steps.append(step))
    assert steps == list(range(7, 13))
    resumed, straight = load_checkpoint(part), load_checkpoint(path)
    assert resumed.spec == TINY and resumed.state["options"]["lr"] == 5e-4
    for name, w in straight.model.state_dict().items():
        assert torch.allclose(resumed.model.state_dict()[name], w, atol=1e-6), name
    assert train(tiny_set, part, TINY, options, resume=True)["seconds"] == 0.0  # already at its steps


def test_a_checkpoint_without_training_state_cannot_be_resumed(tiny_set, tmp_path):
    path = tmp_path / "weights.pt"
    save_checkpoint(path, build_model(TINY), TINY)
    with pytest.raises(CheckpointError, match="no training state"):
        train(tiny_set, path, TINY, TrainOptions(steps=2), resume=True)


def test_a_saved_checkpoint_loads_and_segments_a_frame_of_its_shape(trained):
    path = trained[0]
    seg = NetworkSegmenter(path, score_threshold=0.0)
    K = CameraIntrinsics.from_hfov(212, 120, 87.0)
    rgb = np.random.default_rng(0).integers(0, 255, (120, 212, 3), dtype=np.uint8)
    frame = RGBDFrame(rgb, np.zeros((120, 212), np.float32), K, np.eye(4), 0.0)
    instances = seg.segment(frame)
    assert instances, "an untrained head at confidence 0 keeps its detections"
    check_instances(frame, instances)
    assert {i.class_name for i in instances} <= set(ORGAN_CLASSES)


def test_a_checkpoint_with_other_classes_is_refused_by_name(tmp_path):
    spec = ModelSpec(classes=("cordon", "arm", "spur", "cane", "shoot"), min_size=96, max_size=160)
    path = tmp_path / "shoot.pt"
    save_checkpoint(path, build_model(spec), spec)
    with pytest.raises(CheckpointError, match="shoot"):
        load_checkpoint(path)
    assert load_checkpoint(path, classes=None).spec.classes[-1] == "shoot"


def test_bad_checkpoints_are_one_line_and_exit_2(tmp_path, tiny_set):
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"\x00\x01 not a checkpoint")
    other = tmp_path / "other.pt"
    torch.save({"weights": torch.zeros(3)}, other)
    r = CliRunner()
    for path, words in ((junk, "not a readable checkpoint"), (other, "not a vineprune segmentation checkpoint"),
                        (tmp_path / "missing.pt", "no such checkpoint")):
        res = r.invoke(app, ["seg", "eval", "--data", str(tiny_set), "--model", str(path), "--device", "cpu"])
        assert res.exit_code == 2, res.output
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and "--model" in lines[0] and words in lines[0], lines
    res = r.invoke(app, ["mission", "--segmenter", f"model:{junk}", "--no-live"])
    assert res.exit_code == 2 and "--segmenter" in res.stderr and "junk.pt" in res.stderr, res.output


def test_the_coco_reader_refuses_an_unknown_category_by_name_and_decodes_polygons(tmp_path):
    coco = {"images": [{"id": 1, "file_name": "a.png", "width": 20, "height": 10}],
            "annotations": [{"id": 1, "image_id": 1, "category_id": 7, "segmentation": [[2, 2, 12, 2, 12, 8, 2, 8]],
                             "iscrowd": 0}],
            "categories": [{"id": 7, "name": "cane"}, {"id": 9, "name": "trunk"}]}
    (tmp_path / "annotations.json").write_text(json.dumps(coco))
    with pytest.raises(CocoError, match="'trunk'"):
        read_coco(tmp_path, ORGAN_CLASSES)
    coco["categories"] = coco["categories"][:1]
    (tmp_path / "annotations.json").write_text(json.dumps(coco))
    data = read_coco(tmp_path, ORGAN_CLASSES)
    assert data.label_of == {7: ORGAN_CLASSES.index("cane") + 1}  # by name, whatever the tool's ids
    mask = decode_mask(coco["annotations"][0]["segmentation"], 10, 20)
    assert mask.shape == (10, 20) and 50 <= mask.sum() <= 80


def test_the_dataset_gives_masks_boxes_and_labels_of_its_annotations(tiny_set):
    data = CocoOrgans(read_coco(tiny_set, ORGAN_CLASSES))
    image, target = data[0]
    assert image.shape == (3, 120, 212) and float(image.min()) >= 0.0 and float(image.max()) <= 1.0
    n = len(target["labels"])
    assert n > 0 and target["masks"].shape == (n, 120, 212) and target["boxes"].shape == (n, 4)
    ys, xs = np.nonzero(target["masks"][0].numpy())
    assert target["boxes"][0].tolist() == [xs.min(), ys.min(), xs.max() + 1, ys.max() + 1]


def test_organs_are_matched_by_mask_iou_within_their_class():
    a = np.zeros((10, 10), bool)
    a[2:8, 2:5] = True
    b = np.zeros((10, 10), bool)
    b[0:3, 6:10] = True
    shifted = np.roll(a, 1, axis=0)  # IoU 5/7
    hit, found = match_organs([shifted, b, a], [4, 4, 3], [0.9, 0.8, 0.95], [a, b], [4, 3], 0.5)
    assert hit == [True, False, False]  # b's detection is a cane, the organ a spur; a's detection a spur, the organ a cane
    assert found == [True, False]


def test_evaluation_reports_coco_and_organ_figures_whatever_the_category_ids(trained, tiny_set, tmp_path):
    path = trained[0]
    res = evaluate(load_checkpoint(path), tiny_set, score_threshold=0.0, limit=2)
    assert res["images"] == 2 and 0.0 <= res["mask_ap"] <= 1.0 and 0.0 <= res["box_ap50"] <= 1.0
    organs = res["organs"]
    assert organs["organs"] == sum(v["organs"] for v in res["organs_per_class"].values()) > 0
    assert organs["detections"] > 0 and 0.0 <= organs["precision"] <= 1.0
    # The same set with other category ids (an annotation tool's), without nodes and without ids or areas: the
    # figures of the other classes are the same; the network's node detections count as false.
    coco = json.loads((tiny_set / "annotations.json").read_text())
    new_id = {c["id"]: 10 + 7 * c["id"] for c in coco["categories"] if c["name"] != "node"}
    coco["categories"] = [{"id": new_id[c["id"]], "name": c["name"]} for c in coco["categories"] if c["id"] in new_id]
    coco["annotations"] = [{"image_id": a["image_id"], "category_id": new_id[a["category_id"]],
                            "segmentation": a["segmentation"]} for a in coco["annotations"] if a["category_id"] in new_id]
    other = tmp_path / "renumbered"
    other.mkdir()
    (other / "images").symlink_to(tiny_set / "images")
    (other / "annotations.json").write_text(json.dumps(coco))
    res2 = evaluate(load_checkpoint(path), other, score_threshold=0.0, limit=2)
    for c in ("cordon", "arm", "spur", "cane"):
        assert res2["organs_per_class"][c] == res["organs_per_class"][c], c
    assert res2["organs_per_class"]["node"]["organs"] == 0 and res2["mask_ap_per_class"]["node"] is None


def test_a_mission_segmented_by_the_network_runs_to_its_end(trained, monkeypatch):
    from mission.sim_mission import build_sim_mission
    from perception.network.segmenter import NetworkSegmenter as Network
    from tests.mission_helpers import no_cut, small_config

    path = trained[0]
    cfg = small_config()
    cfg.perception.segmenter.source = f"model:{path}"
    cfg.perception.segmenter.score_threshold = 0.3
    runner, sim, log = build_sim_mission(cfg, rules=no_cut)
    seen = []
    network = runner.services.segmenter._segmenter  # inside the fault injector
    assert isinstance(network, Network)
    segment = network.segment
    monkeypatch.setattr(network, "segment", lambda frame: seen.append(frame) or segment(frame))
    result = runner.run()
    log.close()
    assert seen, "the network segmented the mission's frames"
    assert result.outcome in ("completed", "completed_with_misses"), (result.outcome, result.reason)
    assert sim.world.collisions == []


def test_seg_commands_refuse_bad_input_in_one_line(tmp_path, tiny_set, trained):
    path = trained[0]
    r = CliRunner()

    def refused(args: list[str], *words: str) -> None:
        res = r.invoke(app, args)
        assert res.exit_code == 2, res.output
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in res.output, res.output
        for w in words:
            assert w in lines[0], (w, lines[0])

    refused(["seg", "train", "--data", str(tiny_set), "--out", str(path)], "--out", "exists")
    refused(["seg", "train", "--data", str(tiny_set), "--out", str(tmp_path / "m.pt"), "--arch", "vgg"], "--arch", "vgg")
    refused(["seg", "train", "--data", str(tmp_path), "--out", str(tmp_path / "m.pt"), "--steps", "1"], "annotations.json")
    broken = tmp_path / "broken"
    broken.mkdir()
    coco = json.loads((tiny_set / "annotations.json").read_text())
    (broken / "annotations.json").write_text(json.dumps(coco))
    (broken / "images").mkdir()
    (broken / coco["images"][0]["file_name"]).write_bytes(b"not a png")
    refused(["seg", "eval", "--data", str(broken), "--model", str(path), "--device", "cpu"], "not a readable image")
    refused(["seg", "infer", "--model", str(path), "--image", str(tmp_path / "none.png"), "--out", str(tmp_path / "o")],
            "--image")
    refused(["seg", "eval", "--data", str(tiny_set), "--model", str(path), "--device", "tpu"], "--device", "tpu")


def test_infer_writes_an_overlay_and_the_instances(tmp_path, tiny_set, trained):
    path = trained[0]
    coco = json.loads((tiny_set / "annotations.json").read_text())
    image = tiny_set / coco["images"][0]["file_name"]
    out = tmp_path / "infer"
    res = CliRunner().invoke(app, ["seg", "infer", "--model", str(path), "--image", str(image), "--out", str(out),
                                   "--score", "0", "--device", "cpu"])
    assert res.exit_code == 0, res.output
    listed = json.loads((out / "instances.json").read_text())
    from PIL import Image

    assert Image.open(out / "overlay.png").size == (212, 120)
    index = np.asarray(Image.open(out / "instances.png"))
    assert listed["instances"] and index.shape == (120, 212) and int(index.max()) <= len(listed["instances"])
    for row in listed["instances"]:
        ys, xs = np.nonzero(index == row["index"])
        x0, y0, x1, y1 = row["bbox"]
        assert ((xs >= x0) & (xs < x1) & (ys >= y0) & (ys < y1)).all(), row
