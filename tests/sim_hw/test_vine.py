from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest
import yaml

from sim_hw.config import ProceduralVineConfig
from sim_hw.procedural import _exit_s, generate_vine
from sim_hw.vine import ALLOWED_PARENTS, VineError
from sim_hw.vine_yaml import load_vine, load_vine_file, vine_from_dict

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "vines" / "two_regions.yaml"


def _example_dict() -> dict:
    return yaml.safe_load(EXAMPLE.read_text())


def test_same_seed_same_vine_and_different_seed_different() -> None:
    cfg = ProceduralVineConfig()
    a, b, c = generate_vine(cfg, 11), generate_vine(cfg, 11), generate_vine(cfg, 12)
    assert a.organs.keys() == b.organs.keys()
    for k in a.organs:
        assert np.array_equal(a.organs[k].points, b.organs[k].points)
    assert a.summary() != c.summary() or any(
        not np.array_equal(a.organs[k].points, c.organs[k].points) for k in a.organs.keys() & c.organs.keys()
    )


@pytest.mark.parametrize("seed", range(8))
def test_procedural_vines_respect_the_ranges(seed: int) -> None:
    cfg = ProceduralVineConfig()
    v = generate_vine(cfg, seed)
    regions = v.region_truth()
    assert cfg.regions_per_side[0] <= len(regions) <= cfg.regions_per_side[1] * cfg.sides
    for o in v.organs.values():
        if o.parent is not None:
            assert v.organs[o.parent].kind in ALLOWED_PARENTS[o.kind]
        if o.kind == "cane":
            d0 = 2000 * o.radii[0]
            assert 4.0 - 1e-6 <= d0 <= 20.0 + 1e-6
            nodes = v.nodes_of(o.id)
            assert nodes, "every cane has nodes"
            gaps = np.diff([n.parent_s for n in nodes])
            assert np.all(gaps >= 0.04 - 1e-9) and np.all(gaps <= 0.10 + 1e-9)
    for r in regions:
        assert r.location in ("dorsal", "intermediate", "ventral")
        assert 1 <= len(r.canes) <= 4
        assert r.basal_cane == min(r.canes, key=lambda c: (v.plant_distance(c), c))


@pytest.mark.parametrize("seed", range(6))
def test_canes_grow_from_separate_buds_and_leave_their_parent_near_them(seed: int) -> None:
    cfg = ProceduralVineConfig()
    v = generate_vine(cfg, seed)
    for parent in v.organs.values():
        if parent.kind not in ("spur", "arm"):
            continue
        canes = [o for o in v.organs.values() if o.parent == parent.id and o.kind == "cane"]
        starts = sorted(c.parent_s for c in canes)
        # bud_gap_m apart where the parent is long enough; never on top of each other (4 canes on a 2.5 cm spur)
        assert np.all(np.diff(starts) >= min(cfg.bud_gap_m, 0.005)), (parent.id, starts)
        for c in canes:
            exit_s = _exit_s(c, parent)
            assert exit_s <= 0.025, f"cane {c.id} runs {exit_s:.3f} m inside {parent.kind} {parent.id}"
            first = min(n.parent_s for n in v.nodes_of(c.id))
            assert first >= exit_s + cfg.first_node_m[0] - 1e-9  # the base buds lie below the first count node


def test_generator_covers_the_variety_the_rules_need() -> None:
    cfg = ProceduralVineConfig()
    locations, roots, vertical, growth = set(), set(), set(), set()
    for seed in range(30):
        v = generate_vine(cfg, seed)
        for r in v.region_truth():
            locations.add(r.location)
            roots.add(v.organs[r.root].kind)
            vertical.add(r.vertical)
            growth.add(r.growth)
    assert locations == {"dorsal", "intermediate", "ventral"}
    assert roots == {"spur", "arm", "cane"}
    assert vertical == {True, False}
    assert growth == {"up", "down"}


def test_yaml_example_loads_with_truth() -> None:
    v = load_vine_file(EXAMPLE)
    assert v.summary() == {"cordon": 1, "arm": 0, "spur": 1, "cane": 3, "node": 9}
    regions = v.region_truth()
    assert [r.root for r in regions] == [2, 11]
    assert regions[0].basal_cane == 3 and regions[0].location == "dorsal"
    assert regions[0].vigour_mm == pytest.approx(9.7, abs=0.3)
    assert regions[1].basal_cane == 11 and regions[1].vertical
    assert load_vine(str(EXAMPLE), 0).summary() == v.summary()
    assert load_vine("procedural:3", 0).name == "procedural-3"


def _mutate(fn) -> dict:
    d = _example_dict()
    fn(d)
    return d


@pytest.mark.parametrize(
    ("mutation", "message"),
    [
        (lambda d: d["organs"][1].update({"class": "leaf"}), r"organs\[1\]\.class: expected one of"),
        (lambda d: d["organs"][1].update({"parent": 99}), "organ 99 does not exist"),
        (lambda d: d["organs"][1].update({"parent": 3}), "a spur cannot grow from a cane"),
        (lambda d: d["organs"][3].update({"parent": 2}), r"organs\[3\]\.parent: a node grows on a cane"),
        (lambda d: d["organs"][3].update({"at_m": 5.0}), r"organs\[3\]\.at_m: expected a number in"),
        (lambda d: d["organs"][2].update({"points": [[0, 0, 1]]}), r"organs\[2\]\.points"),
        (lambda d: d["organs"][2].update({"radius_mm": [1, 2]}), r"organs\[2\]\.radius_mm: expected 1 or 4"),
        (lambda d: d["organs"][2].update({"radius_mm": -3}), "radius"),
        (lambda d: d["organs"][2].update({"id": 2}), "duplicate id 2"),
        (lambda d: d["organs"][0].update({"class": "arm", "parent": 2}), "has no cordon"),
        (lambda d: d.update({"organs": [o for o in d["organs"] if o["class"] != "cordon"]}), "needs a parent|no cordon"),
        (lambda d: d["organs"][2].update({"colour": "red"}), r"unknown key\(s\) \['colour'\]"),
        (lambda d: d.update({"wire": {"height_m": 9}}), "wire.height_m"),
    ],
)
def test_bad_vine_files_get_clear_errors(mutation, message: str) -> None:
    with pytest.raises(VineError, match=message):
        vine_from_dict(_mutate(mutation), "bad")


def test_load_errors_for_files(tmp_path: Path) -> None:
    with pytest.raises(VineError, match="does not exist"):
        load_vine_file(tmp_path / "missing.yaml")
    p = tmp_path / "broken.yaml"
    p.write_text("organs: [\n")
    with pytest.raises(VineError, match="not valid YAML"):
        load_vine_file(p)
    with pytest.raises(VineError, match="procedural:SEED"):
        load_vine("procedural:x", 0)


def test_cut_removes_the_part_above_and_what_grows_on_it() -> None:
    v = load_vine_file(EXAMPLE)
    before = copy.deepcopy(v.organs)
    nodes = v.nodes_of(3)
    s = (nodes[1].parent_s + nodes[2].parent_s) / 2  # between node 2 and node 3: keep two count nodes
    rec = v.cut(3, s)
    assert sorted(rec.removed) == [6, 7]
    assert [n.id for n in v.nodes_of(3)] == [4, 5]
    assert v.organs[3].length == pytest.approx(s, abs=1e-9)
    assert v.version == 1
    # Cutting the spur at its base removes the whole region.
    rec = v.cut(2, 0.0)
    assert {2, 3, 4, 5, 8, 9, 10} <= set(rec.removed)
    assert set(v.organs) == {1, 11, 12, 13, 14}
    assert set(before) - set(v.organs) == {2, 3, 4, 5, 6, 7, 8, 9, 10}


def test_every_procedural_seed_and_example_vine_is_plausible_and_clear_of_the_base() -> None:
    """The plausibility bounds (sim_hw.plausibility) hold for what the generator draws: seeds 0..300, one and two
    cordon sides, and the example vines, with the robot's base where the default config puts it."""
    from sim_hw.config import BaseConfig
    from sim_hw.world import base_transform, check_clear_of_base

    T = base_transform(BaseConfig())
    for seed in range(301):
        check_clear_of_base(load_vine(f"procedural:{seed}", 0), T)  # generate_vine validates
    two = ProceduralVineConfig(sides=2)
    for seed in range(0, 301, 10):
        check_clear_of_base(generate_vine(two, seed), T)
    for path in sorted(EXAMPLE.parent.glob("*.yaml")):
        check_clear_of_base(load_vine_file(path), T)


@pytest.mark.parametrize(
    ("mutation", "message"),
    [
        (lambda d: d["organs"][10].update({"radius_mm": 2000}), r"organ 11 \(cane\)\.radius_mm: 2000 mm is beyond 15 mm"),
        (lambda d: d["organs"][0].update({"radius_mm": 61}), r"organ 1 \(cordon\)\.radius_mm: 61 mm is beyond 60 mm"),
        (lambda d: d["organs"][10].update({"radius_mm": 0.3}), r"organ 11 \(cane\)\.radius_mm: 0.3 mm is below 0.5 mm"),
        (lambda d: d["organs"][0]["points"][0].__setitem__(2, -0.01), r"organ 1 \(cordon\)\.points: z -0.010 m is below"),
        (lambda d: d["organs"][1].update({"points": [[-0.10, 0.1, 0.925], [-0.10, 0.1, 0.965], [-0.098, 0.1, 0.985]]}),
         r"organ 2 \(spur\)\.points: starts 100 mm from its parent's axis, beyond 68 mm"),
    ],
)
def test_implausible_vines_name_the_organ_the_value_and_the_bound(mutation, message: str) -> None:
    with pytest.raises(VineError, match=message):
        vine_from_dict(_mutate(mutation), "bad")


def test_a_vine_in_the_robots_base_is_refused_by_the_fake() -> None:
    from sim_hw.sim import build_sim

    d = _example_dict()
    d["organs"][10]["points"] = [[0.15, 0, 0.925], [0.1, -0.2, 0.7], [0.05, -0.35, 0.6], [0.0, -0.40, 0.55]]
    with pytest.raises(VineError, match=r"organ 11 \(cane\)\.points: passes \d+ mm from the robot's base"):
        build_sim(vine=vine_from_dict(d, "near"))
