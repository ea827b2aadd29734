"""Plant graph details that decide the count nodes: node assignment between canes side by side, flying pixels,
organs whose base is hidden, where an organ emerges from its parent, the mask-width fallback, and the scoring of
cuts where canes overlap."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from core.cut import Cut
from perception import polyline as pl
from perception.junction import fit_cylinder_axis, junction_emergence
from perception.measurements import MaskViews, verticality_chord, vigour_mask_width, vigour_mask_width_read
from perception.plant_graph import (
    _place_nodes,
    _prefer_branch,
    _surface_gap,
    choose_parent,
    extended,
    graph_from_organs,
    line_reach,
    main_components,
    node_gap,
    node_misfit,
    set_base,
    visible_emergence,
)
from perception.plant_types import Organ
from perception.rules import assess_regions, plan_cuts
from perception.rules_config import PlantGraphConfig, VigourConfig
from perception.types import Instance
from sim_hw.expected_cuts import check_cut
from sim_hw.vine import Organ as TrueOrgan
from sim_hw.vine import Vine
from tests.perception.test_rules_measurements import frame_with, look_at, ray_cast_cylinder
from tests.rules_helpers import spur_region

VIEW = np.array([1.0, 0.0, 0.0])  # the cameras look along +x


def straight(a, d, length, n=41):
    d = np.asarray(d, float) / np.linalg.norm(d)
    return np.asarray(a, float) + np.linspace(0.0, length, n)[:, None] * d


def two_canes_on_a_spur(r_thin=0.003, r_thick=0.008):
    """A spur standing on the cordon; a thin and a thick cane start on its top side by side, the thin one 6 mm
    nearer the cameras, and slowly diverge."""
    cordon = Organ(1, "cordon", straight([0.4, -0.3, 0.45], [0, 1, 0], 0.6), np.full(41, 0.05))
    spur = Organ(2, "spur", straight([0.4, 0.0, 0.45], [0, 0, 1], 0.06), np.full(41, 0.016), 1, 0.3)
    top = spur.end - np.array([0.0, 0.0, 0.005])
    thin = Organ(3, "cane", straight(top - 0.006 * VIEW, [0, -0.05, 1], 0.25), np.full(41, 2 * r_thin), 2, 0.055)
    thick = Organ(4, "cane", straight(top, [0, 0.05, 1], 0.25), np.full(41, 2 * r_thick), 2, 0.055)
    return graph_from_organs([cordon, spur, thin, thick], view=VIEW)


def node_on(cane: Organ, s: float, nid: int, swell: float = 1.4) -> Organ:
    """A node organ whose centre is where the cameras see a swelling of ``cane`` at ``s``: pi/4 of its radius in
    front of the axis."""
    c = cane.point_at(s) - VIEW * (np.pi / 4.0) * swell * cane.radius
    return Organ(nid, "node", c[None, :], points=c[None, :] + np.zeros((5, 3)))


def test_a_thick_canes_node_that_engulfs_its_thin_neighbour_goes_to_the_thick_one():
    g = two_canes_on_a_spur()
    thin, thick = g.organs[3], g.organs[4]
    s = thick.base_s + 0.012
    n = node_on(thick, s, 10)
    # Both surfaces are within a few mm of the node's centre, the thin cane's the closer: the gap alone would
    # give the node to it.
    assert node_gap(thin, n.axis[0])[0] < node_gap(thick, n.axis[0])[0]
    assert abs(node_gap(thin, n.axis[0])[0] - node_gap(thick, n.axis[0])[0]) < PlantGraphConfig().node_tie_m
    assert node_misfit(n.axis[0], thick, s, VIEW, 1.4) < node_misfit(n.axis[0], thin, node_gap(thin, n.axis[0])[1],
                                                                      VIEW, 1.4)
    _place_nodes(g, [n], PlantGraphConfig())
    assert g.organs[10].parent == 4 and g.organs[10].parent_s == pytest.approx(s, abs=0.003)


def test_a_thin_canes_node_goes_to_the_thin_cane():
    g = two_canes_on_a_spur()
    thin = g.organs[3]
    s = thin.base_s + 0.02
    _place_nodes(g, [node_on(thin, s, 10)], PlantGraphConfig())
    assert g.organs[10].parent == 3 and g.organs[10].parent_s == pytest.approx(s, abs=0.003)


def test_node_gap_is_measured_on_the_part_of_the_cane_outside_its_parent():
    g = two_canes_on_a_spur()
    thick = g.organs[4]
    inside = thick.point_at(0.0)  # the cane's origin, on the spur's axis
    gap, s = node_gap(thick, inside)
    assert s == pytest.approx(thick.base_s, abs=1e-6)
    assert gap > -thick.radius + 1e-3  # not the (negative) gap of a point on its axis


def test_a_node_on_an_unattached_cane_piece_is_left_out():
    g = two_canes_on_a_spur()
    piece = Organ(20, "cane", straight([0.4, 0.06, 0.60], [0, 0, 1], 0.1), np.full(41, 0.008))
    n = node_on(piece, 0.05, 10)
    cfg = PlantGraphConfig(node_tolerance_m=0.1)  # the attached canes are within tolerance too
    _place_nodes(g, [n], cfg, [piece])
    assert 10 not in g.organs
    assert any(u["instance"] == 10 and "unattached cane piece 20" in u["reason"] for u in g.unattached)


def test_flying_pixels_are_left_out_of_an_instance():
    rng = np.random.default_rng(0)
    body = np.column_stack([rng.normal(0.4, 0.002, 800), rng.normal(0.0, 0.002, 800), rng.uniform(0.45, 0.65, 800)])
    second = body[:300] + np.array([0.0, 0.0, 0.25])  # the same cane seen again above an occluder: kept
    flying = np.array([0.55, 0.0, 0.5]) + rng.normal(0.0, 0.003, (8, 3))
    keep = main_components(np.vstack([body, second, flying]), 0.015, 0.1)
    assert keep[:1100].all() and not keep[1100:].any()
    assert main_components(body[:2], 0.015, 0.1).all()


def test_the_pieces_are_those_of_the_graph_of_every_linked_pair_on_dense_and_sparse_clouds():
    """Dense clouds are solved on cubes of the link's size, sparse ones on their pairs: both give the pieces of the
    graph linking every pair within the link, a pair just inside the link joined and one just outside it not."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    def by_pairs(p: np.ndarray, link: float, fraction: float) -> np.ndarray:
        pairs = cKDTree(p).query_pairs(link, output_type="ndarray")
        adj = csr_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(p), len(p)))
        labels = connected_components(adj, directed=False)[1]
        sizes = np.bincount(labels)
        return sizes[labels] >= fraction * sizes.max()

    rng = np.random.default_rng(1)
    for n, link in ((6000, 0.015), (6000, 0.002), (400, 0.015)):
        t, a = rng.uniform(0.0, 0.3, n), rng.uniform(0.0, 2 * np.pi, n)
        cane = np.column_stack([0.006 * np.cos(a), 0.006 * np.sin(a), t])
        stray = rng.uniform(-0.08, 0.08, (200, 3)) + [0.05, 0.0, 0.1]
        p = np.vstack([cane, stray])
        for fraction in (0.0, 0.02, 0.3):
            assert (main_components(p, link, fraction) == by_pairs(p, link, fraction)).all(), (n, link, fraction)
    big = np.column_stack([np.zeros(3000), np.zeros(3000), np.linspace(0.0, 0.3, 3000)])  # dense: solved on cubes
    for gap, joined in ((0.0149, True), (0.0151, False)):
        p = np.vstack([big, big[-1] + [0.0, 0.0, gap] + np.linspace(0.0, 0.1, 1000)[:, None] * [0.0, 0.0, 1.0]])
        assert main_components(p, 0.015, 0.5).all() == joined


def test_an_organ_whose_base_is_hidden_reaches_its_parent_along_its_axis():
    spur = Organ(2, "spur", straight([0.4, 0.0, 0.45], [0, 0, 1], 0.06), np.full(41, 0.016), 1, 0.3)
    cane = Organ(3, "cane", straight([0.4, 0.0, 0.55], [0, 0, 1], 0.2), np.full(41, 0.01))  # starts 4 cm above it
    assert line_reach(cane, 0, spur, 0.06) == pytest.approx(0.032, abs=0.003)  # to the spur's surface
    assert line_reach(cane, 0, spur, 0.03) is None
    assert line_reach(cane, 1, spur, 0.06) is None  # out of its top: away from the spur


def test_a_bud_on_the_spur_beside_a_canes_base_is_not_one_of_the_canes_nodes():
    g = two_canes_on_a_spur()
    spur, thick = g.organs[2], g.organs[4]
    # A blind bud on the spur's front surface 6 mm below its top, where the canes leave it (Table 4.7's node
    # false positive on a spur): within node_tolerance_m of the thick cane's base, but on the spur's wood.
    bud_centre = spur.point_at(spur.length - 0.006) - VIEW * spur.radius
    bud = Organ(10, "node", bud_centre[None, :], points=bud_centre[None, :] + np.zeros((5, 3)))
    gap, s = node_gap(thick, bud_centre)
    assert gap < PlantGraphConfig().node_tolerance_m and s == pytest.approx(thick.base_s, abs=1e-6)
    first = node_on(thick, thick.base_s + 0.015, 11)  # the cane's own first node, 1.5 cm up
    _place_nodes(g, [bud, first], PlantGraphConfig())
    assert 10 not in g.organs
    assert any(u["instance"] == 10 and "a bud at the base of cane" in u["reason"] and "where it leaves spur 2"
               in u["reason"] for u in g.unattached)
    assert [n.id for n in g.nodes_of(4)] == [11]


def test_a_swelling_at_a_canes_base_is_a_base_bud_not_a_count_node():
    margin = PlantGraphConfig().node_base_margin_m
    g = two_canes_on_a_spur()
    base = g.organs[4].base_s
    nodes = [node_on(g.organs[4], base, 12), node_on(g.organs[4], base + margin - 0.001, 13),
             node_on(g.organs[4], base + margin + 0.002, 14)]
    _place_nodes(g, nodes, PlantGraphConfig())
    assert [n.id for n in g.nodes_of(4)] == [14]  # the first count node lies above the crowded base buds
    assert {u["instance"] for u in g.unattached if "a bud at the base of cane 4" in u["reason"]} == {12, 13}
    g = two_canes_on_a_spur()
    _place_nodes(g, [node_on(g.organs[4], base, 12)], PlantGraphConfig(node_base_margin_m=0.0))
    assert g.organs[12].parent == 4  # with no margin a swelling right where the cane leaves the spur is its node


def cane_leaving_a_spur(angle_deg: float = 40.0, r_spur: float = 0.006, r_cane: float = 0.004, at: float = 0.04):
    """A vertical spur and a cane growing from its axis at ``at``, ``angle_deg`` off it: (spur, the cane's true
    axis, the points the cameras see of the cane outside the spur's wood, where its axis leaves the spur's
    surface along the spur)."""
    spur = Organ(2, "spur", straight([0.4, 0.0, 0.45], [0, 0, 1], 0.07), np.full(41, 2 * r_spur), 1, 0.3)
    a = np.radians(angle_deg)
    d = np.array([0.0, np.sin(a), np.cos(a)])
    start = spur.point_at(at)
    axis = straight(start, d, 0.25, 126)
    rng = np.random.default_rng(0)
    s = rng.uniform(0.0, 0.25, 6000)
    phi = rng.uniform(0.5 * np.pi, 1.5 * np.pi, 6000)  # the half facing the cameras
    u = pl.unit(np.cross(d, VIEW))
    w = np.cross(d, u)
    pts = start + s[:, None] * d + r_cane * (np.cos(phi)[:, None] * w + np.sin(phi)[:, None] * u)
    pts = pts[np.linalg.norm((pts - spur.origin)[:, :2], axis=1) > r_spur]
    return spur, axis, pts, at + r_spur / np.tan(a)


def test_where_a_cane_is_seen_to_emerge_does_not_depend_on_how_its_axis_was_extrapolated_back():
    spur, axis, pts, exit_s = cane_leaving_a_spur()
    seen = visible_emergence(Organ(3, "cane", axis, points=pts), spur, 0.02, 0.01)
    assert seen == pytest.approx(exit_s, abs=0.007)  # the junction's seen points, about 1 cm up the cane
    # The axis as perception may fit it: the seen part, extrapolated back to the spur's axis 2 cm too low.
    bad = np.vstack([spur.point_at(0.02), axis[pl.arc_lengths(axis) >= 0.012]])
    cane = Organ(3, "cane", bad, np.full(len(bad), 0.008), 2, 0.02, points=pts)
    seen_bad = visible_emergence(cane, spur, 0.02, 0.01)
    assert seen_bad == pytest.approx(seen, abs=0.001)
    set_base(cane, spur)  # the extrapolated axis' exit alone
    axis_exit = cane.emerge_s
    assert axis_exit < exit_s - 0.003
    set_base(cane, spur, PlantGraphConfig(tip_extension_m=0.0, emerge_seen_weight=1.0))
    assert cane.emerge_s == pytest.approx(seen_bad)
    set_base(cane, spur, PlantGraphConfig(tip_extension_m=0.0))  # the default: their mean
    assert cane.emerge_s == pytest.approx(0.5 * (axis_exit + seen_bad))
    set_base(cane, spur, PlantGraphConfig(emerge_window_m=0.0))  # off
    assert cane.emerge_s == pytest.approx(axis_exit)


def test_a_cane_whose_base_is_hidden_emerges_where_its_axis_leaves_the_parent():
    spur, axis, pts, _ = cane_leaving_a_spur()
    high = pts[np.linalg.norm((pts - spur.origin)[:, :2], axis=1) > 0.02]  # seen only from 2 cm off the spur
    cane = Organ(3, "cane", axis, np.full(len(axis), 0.008), 2, 0.04, points=high)
    assert visible_emergence(cane, spur, 0.02, 0.01) is None
    assert visible_emergence(Organ(3, "cane", axis), spur, 0.02, 0.01) is None  # no points: a hand-built organ
    set_base(cane, spur, PlantGraphConfig())
    alone = Organ(3, "cane", axis, np.full(len(axis), 0.008), 2, 0.04)
    set_base(alone, spur)
    assert cane.emerge_s == pytest.approx(alone.emerge_s)


def test_a_cane_about_as_close_to_its_spur_as_to_the_cordon_grows_from_the_spur():
    cfg = PlantGraphConfig()
    cordon = Organ(1, "cordon", straight([0.4, -0.3, 0.45], [0, 1, 0], 0.6), np.full(41, 0.05))
    spur = Organ(2, "spur", straight([0.4, 0.0, 0.45], [0, 0, 1], 0.06), np.full(41, 0.016), 1, 0.3)
    # Starts beside the spur's foot: 1 mm outside the cordon's surface, 4 mm outside the spur's.
    cane = Organ(3, "cane", straight([0.4, 0.012, 0.476], [0, 0.3, 1], 0.2), np.full(41, 0.01))
    gap_c = _surface_gap(cordon, cane.origin)[0]
    gap_s = _surface_gap(extended(spur, cfg.tip_extension_m), cane.origin)[0]
    assert gap_c < gap_s < gap_c + cfg.branch_preference_m
    assert _prefer_branch(cane, (gap_c, 0, cordon), [cordon, spur], cfg)[2] is spur
    far = PlantGraphConfig(branch_preference_m=0.001)  # the cordon is closer by more than the preference
    assert _prefer_branch(cane, (gap_c, 0, cordon), [cordon, spur], far)[2] is cordon


def test_a_spur_in_line_with_its_arms_tip_grows_from_its_lower_end():
    cfg = PlantGraphConfig()
    cordon = Organ(1, "cordon", straight([0.4, -0.3, 0.45], [0, 1, 0], 0.6), np.full(41, 0.05))
    arm = Organ(2, "arm", straight([0.4, 0.0, 0.45], [0, 0.1, 1], 0.17), np.full(41, 0.021), 1, 0.3)
    # The spur starts 1 mm past the arm's seen end and runs 2.9 cm on in line with it (thinner: 8 mm); its axis
    # was fitted from the top down.
    t = pl.unit(arm.end - arm.point_at(arm.length - 0.01))
    spur = Organ(3, "spur", straight(arm.end + 0.030 * t, -t, 0.029), np.full(41, 0.008))
    reach = extended(arm, cfg.tip_extension_m)
    top, low = _surface_gap(reach, spur.axis[0])[0], _surface_gap(reach, spur.axis[-1])[0]
    assert top < low <= 0.0  # the top lies deeper inside the extension (the arm's end radius) than the foot
    assert choose_parent(spur, [cordon, arm], cfg)[1:] == (1, arm)  # the foot: the lower end along the arm
    # A cane growing from the hidden tip and away from the arm keeps the end on the extension.
    cane = Organ(4, "cane", straight(arm.end + 0.02 * t, [0, 1, 0.3], 0.2), np.full(41, 0.008))
    assert choose_parent(cane, [cordon, arm], cfg)[1:] == (0, arm)
    off = cfg.model_copy(update={"tip_extension_m": 0.0})  # no extension: the foot is the nearer end anyway
    assert choose_parent(spur, [cordon, arm], off)[1:] == (1, arm)


def vertical_cane_seen_from(z_seen: float, top: float, cam_z: tuple[float, float], r: float = 0.0045
                            ) -> tuple[Organ, MaskViews]:
    """A vertical cane of radius ``r`` from z = 0.45 (its base) to ``top``, seen by 6 cameras (at height
    ``cam_z[0]``, looking at ``cam_z[1]``) only above ``z_seen``: its organ (no points) and the views."""
    centre = (0.40, 0.02)
    cams = [look_at([0.12, 0.02 + 0.03 * np.sin(k), cam_z[0]], [0.40, 0.02, cam_z[1]]) for k in range(6)]
    frames, instances = [], []
    for T in cams:
        _, mask = ray_cast_cylinder(T, centre, r, (z_seen, top), erode_px=0)  # nothing seen below z_seen
        frames.append(frame_with(mask, T))
        instances.append([Instance("cane", mask, 0.9, 1)])
    n = int(round((top - 0.45) / 0.005)) + 1
    axis = np.array([[centre[0], centre[1], z] for z in np.linspace(0.45, top, n)])
    return Organ(5, "cane", axis, np.full(n, np.nan)), MaskViews.of_scan(frames, instances)


def test_mask_width_measures_just_above_a_hidden_window():
    r = 0.0045
    cane, views = vertical_cane_seen_from(0.51, 0.60, (0.52, 0.50), r)
    cfg = VigourConfig()  # window 0.46-0.51: hidden
    assert vigour_mask_width(cane, views, cfg.model_copy(update={"hidden_step_m": 0.0})) is None
    assert vigour_mask_width(cane, views, cfg) == pytest.approx(2 * r, abs=0.4e-3)


def test_mask_width_reads_further_up_a_cane_hidden_in_every_view_up_to_its_reach():
    # Window 0.46-0.51 and the stretch above it (to 0.56) hidden in every view (seed 1's 7:2 at perfect: a
    # neighbour in front of the cane's first 17 cm): the cane is read further up, 5 cm at a time, as far as
    # hidden_reach_m above the window, and the plan says where its vigour came from.
    r = 0.0045
    cane, views = vertical_cane_seen_from(0.63, 0.72, (0.67, 0.67), r)
    cfg = VigourConfig()
    d, read = vigour_mask_width_read(cane, views, cfg)
    assert d == pytest.approx(2 * r, abs=0.4e-3)
    assert read is not None and read[0] == pytest.approx(0.112, abs=1e-3) and 0.63 < 0.45 + read[1] <= 0.71 + 1e-9
    assert vigour_mask_width(cane, views, cfg.model_copy(update={"hidden_reach_m": 0.1})) is None  # to 0.61 only
    assert vigour_mask_width(cane, views, cfg.model_copy(update={"hidden_reach_m": 0.0})) is None
    assert vigour_mask_width_read(cane, views, cfg, 0.01, 0.06) == (None, None)  # a stretch given: that stretch


def test_a_vigour_read_above_a_hidden_window_is_said_in_the_plan():
    b, ids = spur_region()
    g = b.graph()
    region = next(r for r in assess_regions(g) if r.root == ids["spur"])
    assert region.vigour_read_m is None and not any("vigour window" in w for w in plan_cuts(g, region).warnings)
    read = replace(region, vigour_read_m=(0.112, 0.21))
    plan = plan_cuts(g, read)
    assert plan.warnings[0].startswith(f"cane {ids['cane']}: no view saw its vigour window") and "0.112-0.210 m" in plan.warnings[0]
    assert read.to_json()["vigour_read_m"] == [0.112, 0.21]


def test_a_cut_inside_the_expected_canes_wood_is_on_it_where_a_thicker_neighbour_overlaps():
    up = np.array([0.0, 0.0, 1.0])
    spur = TrueOrgan(2, "spur", straight([0.0, 0.0, 0.0], up, 0.06), np.full(41, 0.008), 1, 0.1)
    thin = TrueOrgan(3, "cane", straight([0.0, 0.0, 0.055], [0.0, -0.2, 1.0], 0.2), np.full(41, 0.003), 2, 0.055)
    thick = TrueOrgan(4, "cane", straight([0.0, 0.0, 0.055], [0.0, 0.2, 1.0], 0.2), np.full(41, 0.008), 2, 0.055)
    cordon = TrueOrgan(1, "cordon", straight([0.0, -0.3, 0.0], [0, 1, 0], 0.6), np.full(41, 0.02))
    vine = Vine("overlap", {o.id: o for o in (cordon, spur, thin, thick)})
    p = pl.point_at(thin.points, 0.02)  # on the thin cane's axis, inside the thick one's wood
    t = np.array([0.0, -0.2, 1.0]) / np.linalg.norm([0.0, -0.2, 1.0])
    cut = Cut(p, t, designation="1.1.1", kind="base_bud_cut", role="base_bud", organ=3, organ_class="cane",
              direction=np.array([1.0, 0.0, 0.0]), s=0.02, between=(0.01, 0.03), order=1)
    check = check_cut(vine, np.eye(4), cut, cut)
    assert check.organ == 3 and check.placed_right


def spur_points_seen(spur: Organ, cane_axis: np.ndarray, r_cane: float, n: int = 4000) -> np.ndarray:
    """The half of the spur's surface the cameras see (they look along +x), less what lies inside the cane."""
    rng = np.random.default_rng(1)
    r = float(spur.diameters[0]) / 2.0
    s = rng.uniform(0.0, spur.length, n)
    phi = rng.uniform(0.5 * np.pi, 1.5 * np.pi, n)  # normals with a -x component: facing the cameras
    pts = spur.origin + s[:, None] * np.array([0.0, 0.0, 1.0]) + r * np.stack([np.cos(phi), np.sin(phi), 0 * phi], axis=1)
    _, d, _ = pl.closest(cane_axis, pts)
    return pts[d > r_cane]


def test_the_junction_model_finds_where_a_thick_cane_leaves_a_thin_spur_at_a_shallow_angle():
    """A cane thicker than its spur, 25 deg off it (the second cuts placed below the kept cane's true emergence):
    the fitted axes near the junction lean towards what the cameras see (the cane's axis runs too steep, the spur's
    lies off its far side, hidden under the cane), and the cues' mean comes out centimetres low; the two fitted
    cylinders put it within a millimetre."""
    r_spur, r_cane, a = 0.006, 0.0085, np.radians(25.0)
    spur, axis, pts, exit_s = cane_leaving_a_spur(25.0, r_spur, r_cane, 0.035)
    seen_spur = spur_points_seen(spur, axis, r_cane)
    # The axes as perception fits them: the spur's 2 mm off its far side, its diameter measured small under the
    # cane; the cane's seen part extended back along a direction 4 deg too steep (to the spur's axis, too low).
    spur_axis = spur.axis + np.array([0.0, -0.002, 0.0])
    diam = np.where(pl.arc_lengths(spur_axis) > 0.05, 0.007, 2 * r_spur)
    perceived_spur = Organ(2, "spur", spur_axis, diam, 1, 0.3, points=seen_spur)
    tilt = np.radians(4.0)
    d = np.array([0.0, np.sin(a - tilt), np.cos(a - tilt)])
    top = axis[pl.arc_lengths(axis) >= 0.03][0]
    bad = np.vstack([top - d * (0.03 + 0.02), top + d * np.linspace(0.0, 0.2, 41)[:, None]])
    cane = Organ(3, "cane", bad, np.full(len(bad), 2 * r_cane), 2, 0.0, points=pts)
    cane.parent_s = perceived_spur.closest(bad[0])[0]
    set_base(cane, perceived_spur, PlantGraphConfig(junction_window_m=0.0))
    cues, base_cues = cane.emerge_s, cane.point_at(cane.base_s)
    true_base = spur.point_at(0.035) + np.array([0.0, np.sin(a), np.cos(a)]) * r_spur / np.sin(a)
    set_base(cane, perceived_spur, PlantGraphConfig(junction_moves_base=False))
    assert np.allclose(cane.point_at(cane.base_s), base_cues)
    set_base(cane, perceived_spur, PlantGraphConfig())
    assert abs(cues - exit_s) > 0.005  # the cues alone: more than 5 mm off
    assert cane.emerge_s == pytest.approx(exit_s, abs=0.001)
    # The cane's base moves with it: where the base-bud cut, the vigour window and the base bud's margin start.
    assert np.linalg.norm(base_cues - true_base) > 0.005
    assert np.linalg.norm(cane.point_at(cane.base_s) - true_base) < 0.002
    # And the verticality chord starts at the model's base point (on its cylinder axis, not the fitted polyline).
    assert cane.base_point is not None and np.linalg.norm(cane.base_point - true_base) < 0.002
    assert np.allclose(verticality_chord(cane, 0.15, 0.01, junction=True)[0], cane.base_point)
    assert not np.allclose(verticality_chord(cane, 0.15, 0.01)[0], cane.base_point)
    model = junction_emergence(cane, perceived_spur, seen_spur, cues, 0.02, 0.03, 20)
    assert model is not None and model.emerge_s == pytest.approx(cane.emerge_s)
    # Too few points of either organ in its window: no model, the cues' mean stands.
    assert junction_emergence(cane, perceived_spur, seen_spur[:10], cues, 0.02, 0.03, 20) is None
    set_base(cane, perceived_spur, PlantGraphConfig(junction_min_points=10000))
    assert cane.emerge_s == pytest.approx(cues) and cane.base_point is None
    # Depth noise of a millimetre and a half: the cylinders misfit their points, the cues' mean stands.
    noisy = pts + np.random.default_rng(3).normal(0.0, 0.0015, pts.shape)
    cane = Organ(3, "cane", bad, np.full(len(bad), 2 * r_cane), 2, cane.parent_s, points=noisy)
    set_base(cane, perceived_spur, PlantGraphConfig(junction_window_m=0.0))
    cues_noisy = cane.emerge_s
    set_base(cane, perceived_spur, PlantGraphConfig())
    assert cane.emerge_s == pytest.approx(cues_noisy)
    assert junction_emergence(cane, perceived_spur, seen_spur, cues_noisy, 0.02, 0.03, 20) is not None  # ungated


def test_the_junction_model_is_not_used_where_the_cane_continues_its_spurs_axis():
    """A cane 5 deg off its spur's axis (growing on from near its tip): the two cylinders fit, but their axes
    nearly parallel leave no side exit to find (the exit moves by e / sin(angle) with a lateral error e, and whether
    the cane's line leaves the spur's cylinder at all flips with it). Ungated, the model puts the exit at the spur's
    end; gated, the cues' mean stands. A 25 deg junction is modelled, and a gate raised past its angle refuses it."""
    def model_used(angle_deg: float, cfg: PlantGraphConfig) -> bool:
        spur, axis, pts, _ = cane_leaving_a_spur(angle_deg, 0.006, 0.004, 0.04)
        spur = Organ(2, "spur", spur.axis, spur.diameters, 1, 0.3, points=spur_points_seen(spur, axis, 0.004))
        cane = Organ(3, "cane", axis, np.full(len(axis), 0.008), 2, 0.04, points=pts)
        set_base(cane, spur, PlantGraphConfig(junction_window_m=0.0))
        cues = cane.emerge_s
        set_base(cane, spur, cfg)
        assert (cane.base_point is None) == (cane.emerge_s == pytest.approx(cues, abs=1e-9)), (angle_deg, cfg)
        return cane.base_point is not None

    assert model_used(25.0, PlantGraphConfig())
    assert not model_used(25.0, PlantGraphConfig(junction_min_angle_deg=30.0))
    assert model_used(5.0, PlantGraphConfig(junction_min_angle_deg=0.0))
    assert not model_used(5.0, PlantGraphConfig())


def test_a_cylinder_axis_is_found_from_the_half_of_its_surface_the_cameras_see():
    rng = np.random.default_rng(2)
    c, t, r = np.array([0.4, 0.1, 0.5]), pl.unit(np.array([0.0, 0.3, 1.0])), 0.005
    u = pl.unit(np.cross(t, [1.0, 0.0, 0.0]))
    w = np.cross(t, u)
    s, phi = rng.uniform(-0.02, 0.02, 800), rng.uniform(0.5 * np.pi, 1.5 * np.pi, 800)
    pts = c + s[:, None] * t + r * (np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * w)
    pts += rng.normal(0.0, 0.0002, pts.shape)
    start = c + 0.003 * u + 0.002 * w  # the seen points' centroid side, and 5 deg off
    c_fit, t_fit, misfit, _ = fit_cylinder_axis(pts, start, pl.unit(t + 0.09 * w), r)
    off = (c - c_fit) - ((c - c_fit) @ t_fit) * t_fit
    assert np.linalg.norm(off) < 2e-4 and np.degrees(np.arccos(min(1.0, abs(t_fit @ t)))) < 0.5
    assert misfit < 3e-4  # the noise: 0.2 mm


def test_the_junction_model_can_fit_the_parents_radius_where_most_of_it_is_measured_small():
    """Canes hiding most of a spur: its median diameter is the small one measured under them; with
    ``fit_parent_radius`` the spur's cylinder finds its radius from its points."""
    r_spur, r_cane = 0.006, 0.0085
    spur, axis, pts, exit_s = cane_leaving_a_spur(25.0, r_spur, r_cane, 0.035)
    seen_spur = spur_points_seen(spur, axis, r_cane)
    small = Organ(2, "spur", spur.axis, np.where(pl.arc_lengths(spur.axis) > 0.03, 0.007, 2 * r_spur), 1, 0.3,
                  points=seen_spur)
    cane = Organ(3, "cane", axis, np.full(len(axis), 2 * r_cane), 2, 0.035, points=pts)
    around = exit_s - 0.005
    median = junction_emergence(cane, small, seen_spur, around, 0.02, 0.03, 20)
    fitted = junction_emergence(cane, small, seen_spur, around, 0.02, 0.03, 20, fit_parent_radius=True)
    assert median is not None and median.emerge_s < exit_s - 0.005  # a 3.5 mm radius: the cane leaves it early
    assert fitted is not None and fitted.emerge_s == pytest.approx(exit_s, abs=0.001)


def test_the_junction_model_can_fit_the_canes_radius_where_its_first_centimetres_are_measured_large():
    """The parent's wood merged into a cane's first centimetres: its measured diameters there are half as large
    again, its cylinder misfits the points and the model is gated off; with ``fit_child_radius`` the cane's
    cylinder finds its radius from its points and the emergence."""
    r_spur, r_cane = 0.006, 0.0085
    spur, axis, pts, exit_s = cane_leaving_a_spur(25.0, r_spur, r_cane, 0.035)
    seen_spur = spur_points_seen(spur, axis, r_cane)
    parent = Organ(2, "spur", spur.axis, np.full(len(spur.axis), 2 * r_spur), 1, 0.3, points=seen_spur)
    cane = Organ(3, "cane", axis, np.full(len(axis), 3 * r_cane), 2, 0.035, points=pts)
    around = exit_s - 0.005
    assert junction_emergence(cane, parent, seen_spur, around, 0.02, 0.03, 20, 0.0005) is None  # misfit: gated
    fitted = junction_emergence(cane, parent, seen_spur, around, 0.02, 0.03, 20, 0.0005, fit_child_radius=True)
    assert fitted is not None and fitted.emerge_s == pytest.approx(exit_s, abs=0.001)
    true_base = spur.point_at(0.035) + pl.unit(axis[-1] - axis[0]) * r_spur / np.sin(np.radians(25.0))
    assert np.linalg.norm(fitted.exit - true_base) < 0.001
    # Within half and twice the median: a cane measured three times too thin is not fitted back.
    thin = Organ(3, "cane", axis, np.full(len(axis), 0.6 * r_cane), 2, 0.035, points=pts)
    assert junction_emergence(thin, parent, seen_spur, around, 0.02, 0.03, 20, fit_child_radius=True) is None
    assert junction_emergence(thin, parent, seen_spur, around, 0.02, 0.03, 20) is not None  # ungated, not fitted
