"""Registration of the views of a scan (thesis 5.1.3): ICP, a pose graph and its optimisation (Open3D).

Every view's cloud is already in ``base_link`` through the arm's pose, so registration estimates a
*correction* ``C_k`` per view (a rigid transform of ``base_link``): the corrected cloud is ``C_k @ p``.

``chain_loop`` (the thesis' method, O(n) ICP calls): the first view with enough points is the root; each next
view is registered by point-to-plane ICP against the last accepted view (then, when they overlap too little,
against the accepted view with the most points and the root) and joins the pose graph only when the ICP fitness
(fraction of its points with a correspondence within the fine distance) reaches ``min_fitness``;
the last accepted view is registered against the root to close the loop (an uncertain edge that Open3D's line
process may prune). ``pairwise`` (Open3D's multiway tutorial, O(n^2)): ICP between every pair, consecutive
pairs as odometry edges, the others as uncertain loop closures. Both optimise the graph with Levenberg-
Marquardt (``o3d.pipelines.registration.global_optimization``).

The optimised graph is defined up to one rigid transform. ``anchor: root`` keeps the root where the arm put it
(the thesis); ``anchor: measured`` applies the rigid transform that moves all registered points least from where
the arm's poses put them (least squares over every view), which averages out independent per-view pose errors
instead of inheriting the root's. Views whose points the final correction moves farther than
``max_correction_voxels`` are dropped (the arm's pose cannot be that wrong: the registration is).
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np
import open3d as o3d

from perception.config import FusionConfig

lreg = o3d.pipelines.registration


@dataclass
class RegistrationCloud:
    """A view's geometry at the two ICP scales, with normals (positions only, ``base_link``).

    Registration works on Open3D's legacy clouds: on a CPU its ICP, voxel grid and normal estimation run two to
    ten times faster than the tensor versions on the few thousand points a view has at these scales, and its
    pose graph is legacy anyway. The attributed tensor clouds are untouched by registration.
    """

    view: int
    coarse: o3d.geometry.PointCloud
    fine: o3d.geometry.PointCloud

    @property
    def points(self) -> int:
        return len(self.fine.points)

    def fine_points(self) -> np.ndarray:
        return np.asarray(self.fine.points)


def registration_cloud(view: int, positions: np.ndarray, cfg: FusionConfig) -> RegistrationCloud:
    """Down-sample a view's points (``base_link``) for ICP and estimate normals at both scales."""
    r = cfg.registration
    pts = np.asarray(positions, np.float64).reshape(-1, 3)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    full = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    fine = full.voxel_down_sample(cfg.m(r.fine_voxels)) if len(pts) else full
    coarse = fine.voxel_down_sample(cfg.m(r.coarse_voxels)) if len(pts) else full
    for cloud, voxels in ((fine, r.fine_voxels), (coarse, r.coarse_voxels)):
        if len(cloud.points) >= 3:
            cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(cfg.m(voxels * r.normal_radius_factor),
                                                                        r.normal_max_nn))
    return RegistrationCloud(view, coarse, fine)


@dataclass
class PairRegistration:
    """ICP of ``source`` onto ``target``: ``transformation`` maps source points onto the target (base_link)."""

    source: int
    target: int
    transformation: np.ndarray
    fitness: float
    inlier_rmse: float
    information: np.ndarray


def register_pair(source: RegistrationCloud, target: RegistrationCloud, cfg: FusionConfig) -> PairRegistration:
    """Coarse-to-fine point-to-plane ICP, starting from the arm's poses (identity in base_link).

    Fitness and inlier RMSE are those of the fine stage (correspondences within ``fine_distance_voxels``).
    A registration that cannot run (too few points, no normals) has fitness 0.
    """
    r = cfg.registration
    T = np.eye(4)
    fitness, rmse = 0.0, float("nan")
    info = np.zeros((6, 6))
    if min(source.points, target.points) < 3 or not (target.fine.has_normals() and target.coarse.has_normals()):
        return PairRegistration(source.view, target.view, T, fitness, rmse, info)
    estimation = lreg.TransformationEstimationPointToPlane()
    for src, tgt, dist, iters in ((source.coarse, target.coarse, cfg.m(r.coarse_distance_voxels), r.coarse_iterations),
                                  (source.fine, target.fine, cfg.m(r.fine_distance_voxels), r.fine_iterations)):
        res = lreg.registration_icp(src, tgt, dist, T, estimation,
                                    lreg.ICPConvergenceCriteria(relative_fitness=1e-6, relative_rmse=1e-6,
                                                                max_iteration=iters))
        T = np.asarray(res.transformation).copy()
        fitness, rmse = float(res.fitness), float(res.inlier_rmse)
    if fitness > 0:
        info = np.asarray(lreg.get_information_matrix_from_point_clouds(source.fine, target.fine,
                                                                        cfg.m(r.fine_distance_voxels), T))
    return PairRegistration(source.view, target.view, T, fitness, rmse, info)


@dataclass
class ViewRegistration:
    """What registration decided about one view.

    ``reason``: ``root`` (the first accepted view), ``registered`` (accepted), ``no_points`` or
    ``too_few_points`` (below ``min_points``), ``fitness`` (ICP overlap below ``min_fitness``; with pairwise:
    no accepted edge reaches the root), ``moved`` (its correction exceeds ``max_correction_voxels``).
    ``correction`` maps the view's measured points to the fused cloud (base_link); ``T_base_camera`` is the
    corrected camera pose.
    """

    view: int
    accepted: bool = False
    reason: str = "no_points"
    points: int = 0
    target: int | None = None
    fitness: float | None = None
    inlier_rmse_m: float | None = None
    correction: np.ndarray = field(default_factory=lambda: np.eye(4))
    T_base_camera: np.ndarray | None = None
    moved_m: float = 0.0
    camera_shift_m: float = 0.0
    camera_rotation_deg: float = 0.0

    def to_json(self) -> dict:
        def rnd(v: float | None, k: int = 4) -> float | None:
            return None if v is None or not np.isfinite(v) else round(float(v), k)

        return {"view": self.view, "accepted": self.accepted, "reason": self.reason, "points": self.points,
                "target": self.target, "fitness": rnd(self.fitness), "inlier_rmse_mm": rnd(
                    None if self.inlier_rmse_m is None else 1000.0 * self.inlier_rmse_m, 3),
                "moved_mm": rnd(1000.0 * self.moved_m, 3), "camera_shift_mm": rnd(1000.0 * self.camera_shift_m, 3),
                "camera_rotation_deg": rnd(self.camera_rotation_deg, 4)}


@dataclass
class RegistrationReport:
    """The registration of a scan: a decision per view, the loop closure, the optimisation."""

    strategy: str
    views: list[ViewRegistration]
    root: int | None = None
    loop_closed: bool = False
    loop_fitness: float | None = None
    edges: int = 0
    edges_pruned: int = 0
    icp_calls: int = 0
    time_s: float = 0.0

    @property
    def accepted(self) -> list[int]:
        return [v.view for v in self.views if v.accepted]

    def correction(self, view: int) -> np.ndarray:
        return self.views[view].correction

    def to_json(self) -> dict:
        return {"strategy": self.strategy, "accepted": self.accepted, "root": self.root,
                "loop_closed": self.loop_closed,
                "loop_fitness": None if self.loop_fitness is None else round(self.loop_fitness, 4),
                "edges": self.edges, "edges_pruned": self.edges_pruned, "icp_calls": self.icp_calls,
                "time_s": round(self.time_s, 4), "views": [v.to_json() for v in self.views]}


def rigid_fit(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The rigid transform G minimising sum ||G a_i - b_i||^2 (Kabsch / Umeyama without scale)."""
    ca, cb = a.mean(axis=0), b.mean(axis=0)
    H = (a - ca).T @ (b - cb)
    U, _, Vt = np.linalg.svd(H)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ D @ U.T
    G = np.eye(4)
    G[:3, :3] = R
    G[:3, 3] = cb - R @ ca
    return G


def _apply(T: np.ndarray, p: np.ndarray) -> np.ndarray:
    return p @ T[:3, :3].T + T[:3, 3]


def _rotation_deg(R: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0))))


def _optimise(n: int, poses: list[np.ndarray], edges: list[tuple[int, int, PairRegistration, bool]],
              cfg: FusionConfig) -> tuple[list[np.ndarray], int]:
    """Open3D pose-graph optimisation; returns the node poses and the number of pruned edges."""
    pg = lreg.PoseGraph()
    for P in poses:
        pg.nodes.append(lreg.PoseGraphNode(P))
    for s, t, pr, uncertain in edges:
        pg.edges.append(lreg.PoseGraphEdge(s, t, pr.transformation, pr.information, uncertain=uncertain))
    if n < 2 or not edges:
        return poses, 0
    option = lreg.GlobalOptimizationOption(
        max_correspondence_distance=cfg.m(cfg.registration.fine_distance_voxels),
        edge_prune_threshold=cfg.registration.edge_prune_threshold, reference_node=0)
    with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
        lreg.global_optimization(pg, lreg.GlobalOptimizationLevenbergMarquardt(),
                                 lreg.GlobalOptimizationConvergenceCriteria(), option)
    return [np.asarray(node.pose).copy() for node in pg.nodes], len(edges) - len(pg.edges)


def _chain_targets(accepted: list[RegistrationCloud]) -> list[int]:
    """Indices of the accepted views a new view is registered against, in order, until one overlaps it enough:
    the last accepted view (the chain), then the one with the most points, then the root. A sparse view (the
    organs it saw were mostly out of the frame) would otherwise break the chain for every view after it."""
    last = len(accepted) - 1
    largest = max(range(len(accepted)), key=lambda i: accepted[i].points)
    return list(dict.fromkeys([last, largest, 0]))


def _chain_loop(valid: list[RegistrationCloud], status: dict[int, ViewRegistration], cfg: FusionConfig,
                report: RegistrationReport) -> tuple[list[int], list[np.ndarray]]:
    r = cfg.registration
    accepted = [valid[0]]
    edges: list[tuple[int, int, PairRegistration, bool]] = []
    poses = [np.eye(4)]
    for rc in valid[1:]:
        st = status[rc.view]
        best: tuple[int, PairRegistration] | None = None
        for t in _chain_targets(accepted):
            pr = register_pair(rc, accepted[t], cfg)
            report.icp_calls += 1
            if best is None or pr.fitness > best[1].fitness:
                best = (t, pr)
            if pr.fitness >= r.min_fitness:
                break
        assert best is not None
        t, pr = best
        st.target, st.fitness, st.inlier_rmse_m = accepted[t].view, pr.fitness, pr.inlier_rmse
        if pr.fitness < r.min_fitness:
            st.reason = "fitness"
            continue
        st.reason = "registered"
        edges.append((len(accepted), t, pr, False))
        poses.append(poses[t] @ pr.transformation)  # C_source = C_target @ T_source->target
        accepted.append(rc)
    if r.loop_closure and len(accepted) >= 3:
        pr = register_pair(accepted[-1], accepted[0], cfg)
        report.icp_calls += 1
        report.loop_fitness = pr.fitness
        if pr.fitness >= r.min_fitness:
            edges.append((len(accepted) - 1, 0, pr, True))
            report.loop_closed = True
    report.edges = len(edges)
    poses, report.edges_pruned = _optimise(len(accepted), poses, edges, cfg)
    return [a.view for a in accepted], poses


def _pairwise(valid: list[RegistrationCloud], status: dict[int, ViewRegistration], cfg: FusionConfig,
              report: RegistrationReport) -> tuple[list[int], list[np.ndarray]]:
    r = cfg.registration
    n = len(valid)
    kept: dict[tuple[int, int], PairRegistration] = {}
    best: dict[int, PairRegistration] = {}
    for i in range(n):
        for j in range(i + 1, n):
            pr = register_pair(valid[i], valid[j], cfg)
            report.icp_calls += 1
            for k in (i, j):
                if k not in best or pr.fitness > best[k].fitness:
                    best[k] = pr
            if pr.fitness >= r.min_fitness:
                kept[(i, j)] = pr
    # The views connected to the root by accepted edges, with initial poses along a BFS tree.
    adj: dict[int, list[tuple[int, int]]] = {}
    for i, j in kept:
        adj.setdefault(i, []).append((j, 1))  # i is the source of edge (i, j)
        adj.setdefault(j, []).append((i, -1))
    pose_of = {0: np.eye(4)}
    queue = deque([0])
    while queue:
        a = queue.popleft()
        for b, direction in adj.get(a, []):
            if b in pose_of:
                continue
            T = kept[(a, b)].transformation if direction == 1 else kept[(b, a)].transformation
            # C_source = C_target @ T: from a (known) to b.
            pose_of[b] = pose_of[a] @ np.linalg.inv(T) if direction == 1 else pose_of[a] @ T
            queue.append(b)
    members = sorted(pose_of)
    node = {k: m for m, k in enumerate(members)}
    for k in range(1, n):
        st = status[valid[k].view]
        pb = best.get(k)
        if pb is not None:
            other = pb.target if pb.source == valid[k].view else pb.source
            st.target, st.fitness, st.inlier_rmse_m = other, pb.fitness, pb.inlier_rmse
        st.reason = "registered" if k in node else "fitness"
    # Consecutive members (in scan order) are odometry edges, every other pair an uncertain loop closure.
    following = dict(zip(members[:-1], members[1:], strict=True))
    edges = [(node[i], node[j], pr, following.get(i) != j) for (i, j), pr in kept.items() if i in node and j in node]
    report.loop_closed = any(unc for *_, unc in edges)
    report.edges = len(edges)
    poses, report.edges_pruned = _optimise(len(members), [pose_of[k] for k in members], edges, cfg)
    return [valid[k].view for k in members], poses


def register_views(clouds: list[RegistrationCloud | None], cfg: FusionConfig | None = None,
                   T_base_camera: list[np.ndarray] | None = None) -> RegistrationReport:
    """Register the views of a scan; ``clouds[k]`` is view k (None: no points). Never raises on bad data.

    ``T_base_camera`` (optional, the arm's pose of each view) is used to report the corrected camera poses.
    """
    cfg = cfg or FusionConfig()
    r = cfg.registration
    t0 = time.perf_counter()
    report = RegistrationReport(r.strategy, [ViewRegistration(k) for k in range(len(clouds))])
    status = {v.view: v for v in report.views}
    valid: list[RegistrationCloud] = []
    for k, rc in enumerate(clouds):
        n = 0 if rc is None else rc.points
        status[k].points = n
        if rc is None or n == 0:
            status[k].reason = "no_points"
        elif n < r.min_points:
            status[k].reason = "too_few_points"
        else:
            valid.append(rc)
    if not valid:
        report.time_s = time.perf_counter() - t0
        return report
    report.root = valid[0].view
    status[valid[0].view].reason = "root"
    if r.strategy == "pairwise":
        members, poses = _pairwise(valid, status, cfg, report)
    else:
        members, poses = _chain_loop(valid, status, cfg, report)

    # Anchor the graph and drop views the optimisation moved too far (re-anchoring without them).
    fine = {rc.view: rc.fine_points() for rc in valid}
    active = dict(zip(members, poses, strict=True))
    limit = cfg.m(r.max_correction_voxels)
    while active:
        G = np.eye(4)
        if r.anchor == "measured":
            a = np.vstack([_apply(C, fine[v]) for v, C in active.items()])
            b = np.vstack([fine[v] for v in active])
            G = rigid_fit(a, b)
        moved = {v: float(np.max(np.linalg.norm(_apply(G @ C, fine[v]) - fine[v], axis=1))) for v, C in active.items()}
        bad = [v for v, d in moved.items() if d > limit]
        for v in active:
            status[v].moved_m = moved[v]
        if not bad:
            for v, C in active.items():
                st = status[v]
                st.accepted = True
                st.correction = G @ C
            break
        worst = max(bad, key=lambda v: moved[v])
        status[worst].reason = "moved"
        del active[worst]
    if report.root is not None and not status[report.root].accepted and status[report.root].reason == "root":
        status[report.root].reason = "moved"
    for st in report.views:
        if T_base_camera is not None and st.accepted:
            T = st.correction @ np.asarray(T_base_camera[st.view], float)
            st.T_base_camera = T
            st.camera_shift_m = float(np.linalg.norm(T[:3, 3] - T_base_camera[st.view][:3, 3]))
            st.camera_rotation_deg = _rotation_deg(st.correction[:3, :3])
    report.time_s = time.perf_counter() - t0
    return report
