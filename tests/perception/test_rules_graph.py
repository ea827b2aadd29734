"""The plant graph: structure queries on random valid graphs, and clear errors on malformed ones (hypothesis)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from perception.plant_graph import graph_from_organs
from perception.plant_types import PlantGraph, PlantGraphError
from perception.rules import assess_regions, plan_cuts
from tests.rules_helpers import UP, Builder

SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@st.composite
def plants(draw) -> Builder:
    """A random valid plant: 1-4 regions (arm, spur or cane on the cordon), canes on arms and spurs, nodes."""
    b = Builder()
    n = draw(st.integers(1, 4))
    for k in range(n):
        y = -0.25 + 0.15 * k
        kind = draw(st.sampled_from(["arm", "spur", "cane"]))
        tilt = draw(st.floats(-0.6, 0.6))
        down = draw(st.booleans())
        direction = np.array([0.0, tilt, -1.0 if down else 1.0])
        root = b.on_cordon(kind, y, direction, 0.10 if kind == "arm" else 0.06 if kind == "spur" else 0.25,
                           0.02 if kind == "arm" else 0.012 if kind == "spur" else 0.009)
        canes = [root] if kind == "cane" else []
        if kind == "arm" and draw(st.booleans()):
            sp = b.on(root, "spur", 0.09, direction, 0.04, 0.012)
            canes.append(b.on(sp, "cane", 0.03, (0.0, draw(st.floats(-0.5, 0.5)), direction[2]), 0.2, 0.008))
        if kind != "cane":
            for s in sorted(draw(st.lists(st.floats(0.02, 0.05), min_size=0, max_size=3))):
                canes.append(b.on(root, "cane", s, (0.0, draw(st.floats(-0.8, 0.8)), direction[2]), 0.2, 0.009))
        for c in canes:
            at = sorted(draw(st.lists(st.floats(0.02, 0.19), min_size=0, max_size=4, unique=True)))
            b.nodes(c, at)
    return b


@SETTINGS
@given(plants())
def test_valid_random_plants_validate_and_answer_structure_queries(b: Builder):
    g = b.graph()
    roots = g.region_roots()
    assert roots and all(g.organs[r.parent].class_name == "cordon" for r in roots)
    assert [r.parent_s for r in roots] == sorted(r.parent_s for r in roots)
    for o in g.organs.values():
        assert g.cordon_of(o.id) == 1
        if o.class_name == "cane":
            s = [n.parent_s for n in g.nodes_of(o.id)]
            assert s == sorted(s)
    for r in roots:
        sub = g.descendants(r.id)
        assert len(sub) == len(set(sub))
        for i in sub:  # depth-first: every organ comes after its parent
            p = g.organs[i].parent
            assert p == r.id or sub.index(p) < sub.index(i)
    for region in assess_regions(g):
        plan = plan_cuts(g, region)
        assert [c.order for c in plan.cuts] == list(range(1, len(plan.cuts) + 1))
        if plan.cuts and plan.decision in ("spur_cut", "replacement_cut", "base_bud_cut"):
            assert plan.cuts[0].organ == region.basal_cane  # the kept cane is cut first
        for c in plan.cuts:
            assert np.all(np.isfinite(c.point)) and np.linalg.norm(c.axis) == pytest.approx(1.0)


@SETTINGS
@given(plants())
def test_no_cordon_is_a_clear_error(b: Builder):
    organs = {k: v for k, v in b.organs.items() if v.class_name != "cordon"}
    with pytest.raises(PlantGraphError, match="no cordon"):
        PlantGraph(organs).validate()
    b.organs[1].class_name = "arm"  # a cordon mislabelled: an arm without parent
    with pytest.raises(PlantGraphError, match="no cordon"):
        PlantGraph(b.organs).validate()


@SETTINGS
@given(plants(), st.data())
def test_node_without_its_cane_is_a_clear_error(b: Builder, data):
    nodes = [o for o in b.organs.values() if o.class_name == "node"]
    if not nodes:
        b.nodes(next(o.id for o in b.organs.values() if o.class_name in ("cane",)) if any(
            o.class_name == "cane" for o in b.organs.values()) else b.on_cordon("cane", 0.29, UP, 0.2, 0.008), [0.05])
        nodes = [o for o in b.organs.values() if o.class_name == "node"]
    node = data.draw(st.sampled_from(nodes))
    how = data.draw(st.sampled_from(["none", "missing", "wrong_class"]))
    if how == "none":
        node.parent = None
        msg = rf"organ {node.id} \(node\)\.parent: a node must grow from a cane"
    elif how == "missing":
        node.parent = 9999
        msg = rf"organ {node.id} \(node\)\.parent: organ 9999 does not exist"
    else:
        other = data.draw(st.sampled_from([o for o in b.organs.values() if o.class_name in ("cordon", "arm", "spur")]))
        node.parent = other.id
        msg = rf"organ {node.id} \(node\)\.parent: a node cannot grow from a {other.class_name}"
    with pytest.raises(PlantGraphError, match=msg):
        graph_from_organs(b.organs)


@SETTINGS
@given(plants(), st.data())
def test_cycles_are_a_clear_error(b: Builder, data):
    g = PlantGraph(b.organs)
    pairs = [(a, d) for a in g.organs.values() if a.class_name != "cordon"
             for d in g.descendants(a.id) if g.organs[d].class_name != "node"]
    if not pairs:
        a = b.on_cordon("spur", 0.29, UP, 0.05, 0.012)
        pairs = [(b.organs[a], b.on(a, "cane", 0.03, UP, 0.2, 0.008))]
    a, d = data.draw(st.sampled_from(pairs))
    a.parent = d  # a grows from its own descendant
    with pytest.raises(PlantGraphError, match="cycle"):
        PlantGraph(b.organs).validate()
    with pytest.raises(PlantGraphError, match="cycle"):
        PlantGraph(b.organs).chain(a.id)


@pytest.mark.parametrize(("mutate", "msg"), [
    (lambda b: setattr(b.organs[2], "parent", 3), "cycle"),
    (lambda b: setattr(b.organs[2], "class_name", "leaf"), "not one of"),
    (lambda b: setattr(b.organs[2], "axis", np.array([[0.4, 0.0, 0.45], [0.4, 0.0, 0.45]])), "non-zero length"),
    (lambda b: setattr(b.organs[3], "parent", 2) or setattr(b.organs[2], "parent", 3), "cycle"),
    (lambda b: setattr(b.organs[3], "parent", 3), "cycle"),
    (lambda b: setattr(b.organs[2], "parent", 3) or setattr(b.organs[3], "parent", 1), "a spur cannot grow from a cane"),
    (lambda b: setattr(b.organs[2], "parent", None), "must grow from a cordon"),
    (lambda b: setattr(b.organs[3], "parent_s", -1.0), "parent_s"),
])
def test_malformed_graphs_name_the_organ(mutate, msg):
    b = Builder()
    spur = b.on_cordon("spur", 0.0, UP, 0.05, 0.012)
    b.on(spur, "cane", 0.03, UP, 0.2, 0.008)
    mutate(b)
    with pytest.raises(PlantGraphError, match=msg):
        PlantGraph(b.organs).validate()


def test_plant_distance_is_measured_along_the_plant_not_as_height():
    """The thesis' 2022/23 bug: the basal cane is the closest to the cordon along the plant, not the lowest."""
    b = Builder()
    arm = b.on_cordon("arm", 0.0, (0.0, 1.0, 0.15), 0.14, 0.02)  # an arm lying almost along the cordon
    low_far = b.on(arm, "cane", 0.12, UP, 0.2, 0.01)  # 12 cm along the plant, barely above the cordon
    spur = b.on(arm, "spur", 0.02, UP, 0.08, 0.012)
    high_near = b.on(spur, "cane", 0.05, (0.0, 0.5, 1.0), 0.2, 0.01)  # ~8 cm along the plant, 6 cm up
    g = b.graph()
    # Distances to where each organ emerges from its parent (a 20 mm arm, a 12 mm spur).
    arm_dir = np.array([0.0, 1.0, 0.15]) / np.linalg.norm([0.0, 1.0, 0.15])
    cos_up = float(arm_dir @ UP)
    emerge_spur = 0.02 + 0.01 / np.sqrt(1 - cos_up**2) * cos_up
    assert g.plant_distance(low_far) == pytest.approx(0.12 + 0.01 / np.sqrt(1 - cos_up**2) * cos_up, abs=1e-3)
    assert g.plant_distance(high_near) == pytest.approx(emerge_spur + 0.05 + 0.006 / 0.5, abs=1e-3)
    assert g.organs[high_near].origin[2] > g.organs[low_far].origin[2]
    region = assess_regions(g)[0]
    assert region.basal_cane == high_near and region.canes == [high_near, low_far]
