# vineprune configuration: every parameter with its unit. Generated from the pydantic
# models by `vineprune config defaults`; a test keeps this file and the models in step.
robot:  # The arm, its tool and camera.
  hand_eye:  # Pose of ``camera_color_optical_frame`` in ``end_effector_link`` (the hand-eye calibration).
    xyz_m: [0.0, -0.065, 0.06]  # translation (m)
    rpy_rad: [0.0, 0.0, 0.0]  # roll, pitch, yaw (rad), URDF convention
  shears:  # The shears: geometry in ``end_effector_link``, actuation, what they may touch (shears.md).
    tcp_offset_m: 0.2  # blade centre (the TCP) along the tool z axis (m)
    pivot_to_tcp_m: 0.025  # the blade centre lies this far beyond the pivot, inside the opening (m)
    opening_m: 0.03  # opening between the open jaws at the blade centre (m)
    blade:  # One jaw: a plate beside the opening, from the pivot towards the tip, tapering (shears.md section 1).
      thickness_m: 0.003  # extent along the pivot bolt, tool y (m)
      length_m: 0.06  # pivot to tip, along the tool axis (m)
      root_width_m: 0.018  # width across the opening (tool x) at the pivot (m)
      tip_width_m: 0.006  # width across the opening (tool x) at the tip (m)
    hook:  # One jaw: a plate beside the opening, from the pivot towards the tip, tapering (shears.md section 1).
      thickness_m: 0.006  # extent along the pivot bolt, tool y (m)
      length_m: 0.05  # pivot to tip, along the tool axis (m)
      root_width_m: 0.016  # width across the opening (tool x) at the pivot (m)
      tip_width_m: 0.01  # width across the opening (tool x) at the tip (m)
    jaw_segments: 3  # boxes per jaw modelling its taper
    head_width_m: 0.04  # the head behind the pivot, across the opening (m)
    head_thickness_m: 0.03  # the head, along the pivot bolt (m)
    head_length_m: 0.04  # the head, along the tool axis (m; 0: no head)
    body_radius_m: 0.016  # the motor body's radius, a cylinder from the mount to the head (m)
    max_cut_diameter_mm: 25.0  # largest organ the blades cut (mm)
    actuation_s: 0.4  # time to close or open the blades (s)
    touch:  # What the jaws may touch (shears.md section 2): wood, lightly, near the cut being engaged, slowly.
      max_depth_m: 0.002  # deepest modelled overlap of a jaw with wood that is still a touch (m)
      engage_radius_m: 0.04  # a touch only while the blade centre is within this of the cut being engaged: on the final approach, while closing, on the way off (m)
      engage_speed_m_s: 0.1  # a touch only while the blade centre moves no faster than this; the planner slows every motion within engage_radius_m of a cut to it (m/s)
      strict: false  # no touch at all: every contact of a jaw with wood is a collision, and the planner lets the jaws touch only the organ being cut
  limits:  # Joint limits beyond the URDF (which holds position and velocity limits).
    acceleration_rad_s2: [8.6, 8.6, 8.6, 8.6, 8.6, 8.6, 8.6]  # per-joint acceleration limit (rad/s^2), ros2_kortex MoveIt joint_limits.yaml
    jerk_rad_s3: [50.0, 50.0, 50.0, 50.0, 50.0, 50.0, 50.0]  # per-joint jerk limit (rad/s^3); Kinova publishes none, chosen for smooth ruckig moves
    velocity_scale: 1.0  # fraction of the URDF velocity limit used
    acceleration_scale: 1.0  # fraction of the acceleration limit used
  named:  # Named joint configurations (rad), joint_1..joint_7.
    home: [0.0, 0.26, 3.14, -2.27, 0.0, 0.96, 1.57]  # Kinova's SRDF Home pose
    detect: [0.0, -1.796, 3.14159, -2.2774, 0.0, -1.2386, -1.5708]  # camera at (-0.03, 0, 0.50) m in base_link looking along +x, 8.5 deg down, image upright
    fold: [0.0, -0.34, 3.14, -2.54, 0.0, -0.87, -1.57]  # Kinova's Retract pose, wrist turned so the D405 clears the arm: shears over the base
planning:  # Motion planning for the Gen3 and the shears.
  ik:  # Damped-least-squares inverse kinematics.
    damping: 0.05  # DLS damping lambda (m, rad)
    max_iterations: 120  # iterations per seed
    position_tolerance_m: 0.0005  # position error to accept (m)
    orientation_tolerance_deg: 0.5  # orientation error to accept (deg)
    seeds: 8  # seeds tried: current, named configurations, then random
    max_step_rad: 0.25  # largest joint change per iteration (rad)
  collision:  # The planning collision world (python-fcl).
    voxel_m: 0.006  # grid of the vine cloud: one sphere per occupied voxel, at its points' centroid, of radius half of it (m)
    vine_padding_m: 0.002  # extra margin on the vine spheres' radius (m): on the detect depth and the plant model's hidden wood; a scan's surface has its own (scan_surface.padding_m)
    allowed_radius_m: 0.03  # the blade centre this close to a cut is on it: the wood against the jaws there may be touched on the way off or onto it (m)
    anchor_tolerance_m: 0.002  # on a cut, the vine spheres this close to a jaw (and within allowed_radius_m of the blade centre) may be touched on the way off or onto it, as those it touches (m; 0: only those)
    touch_margin_m: 0.005  # the planner lets a jaw touch a vine sphere (robot.shears.touch) only when the sphere's centre, a perceived surface point, lies no deeper in the jaw than robot.shears.touch.max_depth_m less this: the margin for the perceived surface's error: the scanned surface's tail reaches 4 mm, where the cut organ pressed 2.0-2.2 mm into a blade with the centres 2 mm out (m; the default keeps them 3 mm out of the jaws)
    touch_radius_margin_m: 0.005  # the planner allows touches only while the blade centre is within robot.shears.touch.engage_radius_m less this of the cut (m)
    front_plane: false  # add the thesis' plane in front of the vine as an obstacle
    front_plane_offset_m: 0.1  # plane distance in front of the cordon (m)
    ground_margin_m: 0.05  # keep the arm this far above the ground (m)
    row_keepout: true  # in a perceived scene, keep the arm out of the row's plane under the wire where no camera has seen through: the trunks stand there, and the detect poses, which look at the cordon, do not see them
    row_keepout_below_wire_m: 0.12  # the keep-out's top lies this far below the wire (m; the cuts near the cordon stay above it)
    row_keepout_cell_m: 0.03  # the keep-out's cubes (m): a cell two camera views have seen through leaves it
    row_keepout_half_width_m: 0.06  # the keep-out reaches this far either side of the wire's plane (m; a trunk is up to 7 cm thick, leaning)
    local_radius_m: 1.2  # vine points farther than this from the base are ignored (m)
  scan_surface:  # How a region's scan becomes obstacle points of the planning scene (``planning.surface``).
    method: tsdf  # tsdf: the surface the accepted views agree on (a truncated signed distance field of their depth) and the scan's points it does not explain; points: every point of the fused cloud as measured
    voxel_m: 0.002  # the TSDF's voxel (m)
    trunc_voxels: 4.0  # the TSDF's truncation distance, in voxels (the band round each depth pixel that a view updates)
    min_views: 2.0  # the surface is extracted where at least this many views updated the voxel
    keep_m: 0.004  # a scan point farther than this from the TSDF surface and that no view looked straight past stays an obstacle as measured (m)
    past_margin_m: 0.005  # a view looked past a point when its depth there lies this far beyond it (m)
    padding_m: 0.001  # with tsdf, the margin the planning scene adds to the radius of this surface's spheres instead of collision.vine_padding_m: the surface averages the depth noise the detect depth and a scan's raw points keep (bench.diagnostics.scan_filter), but its error still reaches 4 mm (0: the head grazed a cane 4.3 mm from the nearest surface point, bench.diagnostics.collisions --seed 4) (m)
    hidden_past_views: 2  # a point of the plant model's unseen wood (the organs' backs) that this many of the scan's views looked straight past is left out of the planning scene: the model lies off the wood there, in space the cameras saw empty (0: keep every point)
  planners:  # Cartesian, joint-interpolation and sampling planners.
    cartesian_step_m: 0.005  # Cartesian waypoint spacing (m)
    cartesian_step_deg: 2.0  # Cartesian orientation step (deg)
    jump_threshold_rad: 0.15  # largest joint change between waypoints (rad)
    joint_resolution_rad: 0.02  # collision-check spacing in joint space (rad)
    sampling_iterations: 400  # iterations of OMPL RRTConnect before it gives up (seeded from the planner's generator: the same problem gets the same path)
    sampling_time_s: 3.0  # wall-clock cap of one RRTConnect call (s); a safety net only: a call it stops is not reproducible
    sampling_range_rad: 0.6  # RRTConnect step (rad)
    validate_resolution_rad: 0.005  # fine validator spacing (rad)
  tasks:  # The four pruning tasks (thesis chapter 6).
    approach_distances_m: [0.08, 0.05, 0.12, 0.15]  # approach/retreat distances along the tool axis tried in order (m)
    retreat_tilts_deg: [25.0]  # when no back-off straight along the tool axis serves (none plans, or its timed trajectory fails the validator), back-offs tilted this far from it towards each of the tool's four sides are tried, at the first approach distance (deg; (): none): a hook wrapped round wood may leave it sideways where straight back would drag it
    cut_yaw_deg: [0.0, 15.0, -15.0, 30.0, -30.0, 45.0, -45.0, 60.0, -60.0, 75.0, -75.0, 90.0, -90.0]  # approach rotations about the organ axis (deg)
    cut_pitch_deg: [0.0, 15.0, -15.0, 30.0, -30.0, 45.0, -45.0, 60.0, -60.0]  # approach tilts towards or away from the organ (deg)
    cut_roll_deg: [0.0, 15.0, -15.0, 30.0, -30.0, 45.0, -45.0]  # blade-plane rotations about the tool axis (deg)
    max_cut_poses: 6  # best-ranked cut poses tried by plan_to_cut
    cut_pose_candidates: 600  # reachable pose candidates plan_to_cut checks with IK and collision, per point (best first: the first collision-free ones end the search; a cut no pose fits costs them all)
    cut_slide_m: [0.003, -0.003, 0.006, -0.006, 0.01, -0.01, 0.015, 0.02]  # offsets along the organ tried, in order, when no pose at the pruning point is collision-free; only those inside the cut's window (the rules' bounds less a margin) (m)
    behind_limit_deg: 80.0  # max angle of the approach from the into-row direction (deg)
    scan_distance_m: 0.3  # camera distance to the scan target (m)
    scan_yaw_deg: 10.0  # square pattern half-width in yaw (deg)
    scan_pitch_deg: 5.0  # square pattern half-height in pitch (deg)
    scan_views: 12  # frames captured along the square pattern
    scan_edge_deviation_m: 0.05  # a scan edge whose camera path strays farther than this from the straight edge fails that scan variant (a joint-interpolated edge to another IK branch) (m)
    velocity_scale: 1.0  # fraction of the joint velocity limits used by the tasks
    engage_speed_fraction: 0.9  # the tasks move the blade centre within robot.shears.touch.engage_radius_m of a cut at this fraction of robot.shears.touch.engage_speed_m_s
  cost: path_length  # cost of alternatives(): path_length (of the shears), duration or clearance
perception:  # Perception: segmentation, fusion, plant graph.
  segmenter:  # Which segmenter turns frames into organ instances (``perception.segmenter``).
    source: oracle  # oracle: the simulator's true labels degraded to thesis-level noise (``mission.segmentation_noise``; the simulated robot only); model:FILE: the organ network of a checkpoint written by ``vineprune seg train``, which sees only the colour image, as on a real vine
    score_threshold: 0.7  # a network's detections below this confidence are dropped (the thesis: 0.7)
    device: cpu  # where the network runs (auto: cuda when torch sees a GPU)
    threads: null  # torch threads for the network (null: torch's default)
  fusion:  # Multi-view fusion of segmented RGB-D views of a pruning region into one instance-labelled cloud.
    voxel_size_m: 0.0025  # the one scale: merged cloud keeps one point per voxel; every distance below is a multiple (m)
    view:  # Per-view processing of the segmenter's masks and the depth image (thesis 5.1.2).
      merge_overlap: 0.5  # same-class masks overlapping by this fraction of the smaller one are merged into one (fraction)
      min_mask_area_px: 20  # masks smaller than this after merging are dropped (px)
      erode_px: 1  # pixels peeled off every mask boundary before back-projection: drops mixed and flying pixels (px)
      min_depth_m: 0.07  # closest depth kept; the D405 starts at 7 cm (m)
      max_depth_m: 0.5  # farthest depth kept; the D405 ends at 50 cm (m)
      behind_jump_m: 0.01  # a mask pixel whose depth lies this much beyond the lower quartile of its own mask's depths within 2 px is dropped: a mask drawn past its organ's outline takes what lies behind it (0: off) (m)
    registration:  # ICP between views and pose-graph optimisation (thesis 5.1.3); distances in voxels.
      strategy: chain_loop  # chain_loop: ICP between consecutive accepted views plus one loop closure (O(n)); pairwise: every pair, as in Open3D's multiway tutorial (O(n^2))
      min_fitness: 0.5  # a view joins the pose graph only if ICP overlaps this fraction of its points (fraction)
      points: scene  # scene: register on every valid depth pixel in range (geometry does not depend on what the segmenter found); masked: only on the segmented points, as the thesis did
      edge_jump_voxels: 4.0  # scene points: pixels with a depth step larger than this to a neighbour are left out (voxels)
      min_points: 50  # views with fewer fine registration points are rejected (points)
      coarse_voxels: 6.0  # voxel of the coarse ICP stage (voxels)
      coarse_distance_voxels: 8.0  # max correspondence distance of the coarse ICP stage (voxels)
      fine_voxels: 3.0  # voxel of the fine ICP stage (voxels)
      fine_distance_voxels: 3.0  # max correspondence distance of the fine stage, also that of fitness (voxels)
      normal_radius_factor: 2.0  # radius of the normal estimate, in voxels of its ICP stage (factor)
      normal_max_nn: 30  # most neighbours used for one normal (points)
      coarse_iterations: 20  # most ICP iterations at the coarse stage (iterations)
      fine_iterations: 15  # most ICP iterations at the fine stage (iterations)
      loop_closure: true  # close the chain with an edge from the last accepted view to the first (on / off)
      edge_prune_threshold: 0.25  # line-process weight below which Open3D prunes an uncertain edge (weight, 0-1)
      max_correction_voxels: 8.0  # views whose points the optimised pose moved farther than this from the arm's pose are dropped (voxels)
      anchor: measured  # measured: place the registered views where the arm's poses put them on average (least squares); root: keep the first accepted view where the arm put it
    clustering:  # Instances across views (thesis 5.3) and the density fallback (5.1.5); distances in voxels.
      association_voxels: 4.0  # voxel of the occupancy grids compared by 3D IoU (voxels)
      iou_threshold: 0.3  # a view's instance joins a global one of its class at this 3D IoU (fraction)
      containment_threshold: 0.6  # ... or when this fraction of the smaller of the two lies inside the other, e.g. a partial view (fraction)
      min_instance_points: 5  # a view's instance with fewer points is treated as having no instance evidence (points)
      dbscan_eps_voxels: 3.0  # DBSCAN neighbourhood for points without instance evidence (voxels)
      dbscan_min_points: 5  # DBSCAN core-point neighbours (points)
      min_cluster_points: 5  # fallback clusters smaller than this, not touching an instance, stay unassigned (points)
      min_instance_views: 1  # global instances seen in fewer views are dropped, their points left unassigned (views)
rules:  # The plant model and the agronomic pruning rules (thesis 1.2, 4.2, 5.1.6).
  plant:  # building the plant graph from the fused cloud
    min_views: 3  # an arm, spur or cane instance seen in fewer views is a segmentation false positive and dropped (views)
    min_node_views: 2  # the same for nodes (views)
    min_points: 15  # instances with fewer fused points are dropped (points)
    outlier_link_m: 0.015  # points of an instance closer than this are linked into pieces; see outlier_fraction (m)
    outlier_fraction: 0.1  # pieces of an instance with fewer points than this fraction of its largest piece are flying pixels and left out (0: keep every point) (fraction)
    skeleton_voxel_m: 0.006  # grid of the coarse skeleton the axis is ordered along; at least 0.8 of the organ's width (m)
    axis_step_m: 0.008  # spacing of the fitted axis vertices (m)
    bandwidth_widths: 1.5  # axis smoothing bandwidth of arms, spurs and canes, in organ widths
    cordon_bandwidth_widths: 3.0  # the same for the cordon, whose top the regions' roots hide (organ widths)
    axis_interpolate_one_sided: false  # where the axis' local fit has its points on one side only (beside a stretch hidden in every view, longer than the bandwidth) and its extrapolation runs off (axis_one_sided_tolerance), interpolate the axis between the fits on either side and the one-sided neighbourhoods' mean points instead: the extrapolation can fold the axis back on itself (off by default: net even on eval rules at perfect, docs/rules-history.md)
    axis_one_sided_tolerance: 0.5  # with axis_interpolate_one_sided, a run of one-sided fits is replaced only where its extrapolation lies more than this many bandwidths (about 1.5 organ widths each) off the interpolated course; 0: every one-sided fit (with 0 the mission benchmark's vine 4 got a wrong second cut and a collision)
    attach_tolerance_m: 0.02  # a child's origin may lie this far outside its parent's surface and still grow from it (m)
    branch_preference_m: 0.005  # an organ whose end lies about as close (within this) to an arm or spur as to the cordon grows from the arm or spur: the cordon's thick wood is near every organ's start at a region's base (m)
    attach_tie_m: 0.005  # parents whose surfaces lie within this of the closest one to an organ's axis end are told apart by the organ's own points within emerge_window_m of that end: the closest to them wins (0: the axis end alone decides) (m)
    reach_back_m: 0.06  # an arm, spur or cane starting farther than attach_tolerance_m from every allowed parent (its base hidden) grows from the parent its axis, extended straight back this far, runs into (0: off) (m)
    tip_extension_m: 0.03  # canes hide the tip of the arm or spur they grow from: its axis may go on this far past its seen end to meet them (m)
    emerge_window_m: 0.02  # where an arm, spur or cane is seen to emerge along its parent: the median, projected on the parent's axis, of its points within this of its lowest seen point along its axis (0: off, only where its extrapolated axis leaves the parent's surface) (m)
    emerge_seen_weight: 0.5  # where an organ emerges along its parent: this weight on where it is seen to emerge, the rest on where its extrapolated axis leaves the parent's surface (ratio)
    emerge_gap_m: 0.01  # the seen emergence is used only when the lowest seen point lies within this of the parent's surface (farther: its base is hidden) (m)
    junction_window_m: 0.02  # where a cane emerges from a spur or an arm, by the junction model: a cylinder of the cane's radius is fitted to its points within this of its lowest seen point along its axis, one of the parent's to the parent's points within junction_parent_window_m below the emergence of the two cues above, and the cane emerges where its cylinder's axis leaves the parent's cylinder (0: off, the mean of the two cues) (m)
    junction_parent_window_m: 0.03  # the junction model's parent cylinder is fitted to the parent's points this far below the cues' emergence (m)
    junction_max_misfit_m: 0.0005  # the junction model is used only when both cylinders fit their points this well (the median distance of the points from the surface): with depth noise of a millimetre or more (the thesis' D405) the fit slides along the junction and the cues' mean is the better (m)
    junction_min_angle_deg: 10.0  # the junction model is used only when the two fitted axes cross at least at this angle: a lateral error e of the cylinders moves where the cane's axis leaves the parent's by about e / sin(angle), and a cane continuing its parent's axis (growing from its tip) has no side exit to find (deg)
    junction_fit_parent_radius: true  # the junction model fits the parent cylinder's radius too (from the parent's median one, kept within half and twice it; false: the median of its measured diameters, which canes hiding the parent's top pull small)
    junction_fit_child_radius: false  # the junction model fits the cane cylinder's radius too (from the cane's median one over its first 6 cm, kept within half and twice it; false: that median, which the parent's wood merged into the cane's first centimetres can pull large)
    junction_moves_base: true  # where the junction model places a cane's emergence, its base (base_s: where its axis leaves the parent's wood, along the cane) moves there too: the base-bud cut, the vigour window and the base bud's margin start from it (false: the base stays where the cane's perceived axis leaves the parent)
    junction_min_points: 12  # the junction model needs this many points of each organ in its window, else the cues' mean is kept
    node_tolerance_m: 0.012  # a node's centre may lie this far outside its cane's surface (m)
    node_tie_m: 0.004  # canes whose surfaces are within this of the closest one to a node's centre (side by side at their spur) are told apart by where the node's visible surface lies (m)
    node_swell: 1.4  # a node is this many times as wide as its cane (the swelling of a bud; ratio)
    node_base_margin_m: 0.006  # a node within this of where its cane leaves the parent is a bud crowded at the cane's base (its base buds, or a blind bud on the parent's wood), not a count node (m)
    node_merge_m: 0.015  # nodes closer than this along one cane are one node seen in pieces (m)
    join_gap_m: 0.05  # a cane piece starting this close to the end of another, in line with it, continues it (m)
    join_angle_deg: 35.0  # ... within this angle of its direction (deg)
    depth_bias_correction: true  # the camera sees the front half of an organ: move its fitted axis back by pi/4 of its radius
  vigour:  # the basal cane's vigour (diameter) estimation
    estimator: mask_width  # mask_width: the trimmed mean over the views of the cane's mask width across its axis times the axis' depth (needs the segmented views; falls back to silhouette without them); silhouette: the same width read on the fused points' rays; baseline: the thesis' 20 vertical segments with outlier removal
    from_m: 0.01  # vigour is the mean diameter from here (m above where the cane leaves its parent)
    to_m: 0.06  # ... to here (m above where the cane leaves its parent)
    min_mask_views: 2  # mask_width: views that must measure the cane (views)
    occluder_px: 2.0  # mask_width: a width sample whose run ends this close to another organ's mask in front (the parent the cane grows out of, a neighbour) is left out: it measures a sliver; so is one whose projected axis lies behind another surface in that view (depth nearer than the axis by more than the cane's radius plus depth_edge_m: the mask there is what hides it) (0: keep them all) (px)
    depth_edge_px: 2.0  # mask_width: each edge of the mask's run across the cane moves by up to this onto the depth image's edge of the cane (a segmenter's boundary is off by a pixel or two; 0: the mask's edges) (px)
    depth_edge_m: 0.015  # mask_width: depth within the cane's radius plus this of its axis' depth is the cane's (m)
    seen_gap_m: 0.004  # mask_width: the cane's mask is read only at axis samples within this of one of its own cloud points (along the axis): where no point of it lies the cane was hidden in every view, its axis is interpolated there, and the mask on that axis is the occluder's (0: every sample) (m)
    hidden_step_m: 0.05  # mask_width: the cane is measured over this stretch just above the window as well: its widths, brought down to the window along the cane's measured taper, join the window's (a window hidden in most views is measured there) (0: the window alone) (m)
    hidden_reach_m: 0.2  # mask_width: when fewer than min_mask_views views measured the window and the hidden_step_m above it (a neighbour in front of the cane's base in every view), the cane is read further up, hidden_step_m at a time, until that many views have, or this far above the window; the taper carries those widths down to it, and the plan warns (0: no further) (m)
    width_percentile: 65.0  # mask_width: a view's width is this percentile of its samples across the cane: above the median, since an organ in front only ever narrows a sample; not far above it, since the widths come in whole pixels and a high percentile of them leans wide (%)
    taper_min_span_m: 0.02  # mask_width: the cane's taper (the slope of its widths along its axis, Theil-Sen over every view's samples) is fitted when they span this much of it, else taken as none (m)
    taper_max_per_m: 4.0  # mask_width: a fitted taper steeper than this fraction of the cane's width per metre is not its taper (a neighbour hiding more of it further up, an axis leaving it): none is used then (1/m)
    baseline_segments: 20  # vertical segments of the baseline estimator
    baseline_outlier_iqr: 1.5  # baseline: segment widths beyond this many IQRs of the quartiles are outliers
    slice_m: 0.01  # silhouette: length of the slices along the axis (m)
    edge_loss_px: 1.0  # pixels each mask edge loses before back-projection (fusion's erode_px); added back to the width (px)
    surface_tolerance_m: 0.012  # silhouette: points farther than this outside the organ are ignored (m)
  assessment:  # thresholds of the per-region assessments
    alpha_dorsal_deg: 120.0  # eq. 4.1: arc on top of the cordon that is dorsal (deg)
    alpha_ventral_deg: 120.0  # eq. 4.1: arc under the cordon that is ventral (deg)
    location_probe_m: 0.01  # eq. 4.1: the root's direction is read this far outside the cordon's surface (m)
    alpha_lateral_deg: 30.0  # eq. 4.2: largest lean along the row of a vertical basal cane (deg)
    alpha_cross_deg: 30.0  # eq. 4.2: largest lean across the row of a vertical basal cane (deg)
    verticality_length_m: 0.15  # eq. 4.2 is measured on the chord from where the basal cane emerges to this far along it (its seen end when shorter); 0: the whole seen cane, as the thesis did (whose top depends on the framing) (m)
    verticality_start: junction  # where the perceived chord starts: junction: where the junction model's cylinder axis of the basal cane leaves its parent's wood, where the model fitted it (the fitted axis' first centimetres, where the cane's underside merges into its parent, are pulled sideways); axis: on the fitted axis (with verticality_base_skip_m); the expert's truth takes the true axis point
    verticality_base_skip_m: 0.01  # where the chord starts on the fitted axis, its start is carried back down from this far above where the basal cane emerges, along the axis' chord over the next 3 cm; 0: the axis point itself (m)
    vigour_band_mm: [7.0, 18.0]  # basal canes with vigour inside [min, max] are kept (mm)
    spacing_threshold_m: 0.075  # eq. 4.4: a new region closer than this to its neighbour is too close (m)
    spacing_aggregate: min  # eq. 4.4 over the two adjacent regions: min (the text: closer than the threshold to a neighbour) or max (the thesis' formula)
  placement:  # where the cuts go
    count_nodes: 2  # count nodes kept on the kept cane (N)
    cut_above_node_m: 0.035  # eq. 4.5's d: the cut goes this far above node N when node N + 1 is missing, and this far above the cane's base for a base-bud cut without a node (m)
    min_parent_span_m: 0.02  # the second cut on the parent is made only when the parent extends this far above where the kept cane emerges (the cut, half way, is then half of it from the kept cane) (m)
    span_uncertainty_m: 0.005  # a *measured* span counts as reaching min_parent_span_m when it is at most this much shorter: where the parent is short the second cut is optional, so a perceived graph errs on the side of making it (the expert, who sees the true span, does not) (m)
    next_organ_margin_m: 0.005  # a second cut moved up the parent to clear the kept cane stays this far below where the next organ up is *measured* to emerge: above, it may pass over the next organ's true emergence and leave it on the plant (the expert, who sees the true geometry, uses 0) (m)
    next_organ_margin_fallback_m: 0.0015  # when no point of the span clears the kept cane next_organ_margin_m below the next organ, the search goes on up to this far below it, rather than leave the parent above the kept cane uncut; at most next_organ_margin_m (larger: never used) (m)
    first_node_within_m: 0.06  # a cane's first count node lies within this of where it leaves its parent (its base buds below it): when the first node seen lies further up and the cane has a stretch below it longer than hidden_stretch_m that no view saw (no cloud point of it), one node is presumed hidden there and counted (0: count only the nodes seen) (m)
    hidden_stretch_m: 0.02  # the shortest stretch of a cane, from its base up to its first node seen, with no cloud point of it that can hide a node (first_node_within_m) (m)
    kept_clearance_m: 0.002  # the second cut is not made when the parent's surface there comes closer than this to the kept cane: the blades would hit it (m)
    clean_cut_offset_m: 0.01  # a clean cut goes this far outside the cordon's surface, on the root (m)
    follow_up_within_m: 0.15  # when the node a cut is placed above is missing (the kept cane's node N + 1, a base-bud cut's first node) and the cane's seen end lies less than this beyond the last node seen (its base for a base-bud cut), the plan asks for a follow-up scan centred on that end (``CutPlan.follow_up``): the cane may run on out of the scan's views; 0: never (m)
    second_look_scale: 1.6  # when a second cut is dropped because the parent's surface comes closer than kept_clearance_m to the kept cane everywhere it may go, the plan asks for a second look (``CutPlan.second_look``): the region is scanned again, centred on the same target, with the square pattern this many times wider, and its cuts are planned again from both scans (a cane seen to hug its parent is often one whose gap to it, or a neighbour touching it, the first views did not separate); 0: never (factor)
  decision_table:  # rows tried in order; the first whose conditions all hold decides; the last must have none
    - when:
        location: [ventral]
        has_cane: null
        new_region: null
        too_close: null
        vertical: null
        vigour_in_band: null
        basal_parent: null
        growth: null
      cut: clean_cut
      reason: ventral region
    - when: {location: null, has_cane: false, new_region: null, too_close: null, vertical: null, vigour_in_band: null,
        basal_parent: null, growth: null}
      cut: no_cut
      reason: 'no cane seen in the region: left for a person (not in the thesis'' table)'
    - when: {location: null, has_cane: null, new_region: true, too_close: true, vertical: null, vigour_in_band: null,
        basal_parent: null, growth: null}
      cut: clean_cut
      reason: new region too close to its neighbour
    - when:
        location: null
        has_cane: null
        new_region: null
        too_close: null
        vertical: true
        vigour_in_band: true
        basal_parent: [spur, cordon]
        growth: null
      cut: spur_cut
      reason: vertical basal cane of good vigour on a spur or the cordon
    - when:
        location: null
        has_cane: null
        new_region: null
        too_close: null
        vertical: true
        vigour_in_band: true
        basal_parent: [arm]
        growth: null
      cut: replacement_cut
      reason: vertical basal cane of good vigour on an arm
    - when: {location: null, has_cane: null, new_region: null, too_close: null, vertical: null, vigour_in_band: null,
        basal_parent: null, growth: null}
      cut: base_bud_cut
      reason: basal cane not vertical or out of the vigour band
mission:  # How the mission tree sequences and recovers.
  tick_s: 0.05  # time between ticks of the tree (s, robot time)
  timeout_s: 900.0  # robot time after which the mission is stopped safely (s; time paused by the operator does not count)
  estop_wait_s: 60.0  # after an e-stop or arm fault with the shears in the canopy, the safe stop waits this long for it to be cleared, then backs out along the tool axis; not cleared by then, the arm holds where it stopped (s, robot time)
  safe_stop_timeout_s: 120.0  # a safe stop (and the wait for the e-stop) that has not ended after this long is cut short: the runner halts the arm, opens the shears and ends the mission (s, robot time)
  detect_yaw_offsets_rad: [0.0, 0.45, -0.45]  # detect poses: joint_1 offsets from the named detect configuration (rad)
  detect_tilts_rad: [0.6]  # more detect poses at every yaw offset, each with joint_6 turned by one of these from the named detect configuration (positive: the camera looks up at the canes above the cordon), so that the planning scene holds the canopy wherever the arm may move; their depth joins the planning scene, regions come from the level poses (rad; empty: none; a negative tilt would look down, but from the detect configuration it puts the shears body into the shoulder and the move is refused)
  region_merge_m: 0.03  # detections closer than this are one region (m); the rules stage also recognises a region detected twice (duplicate_region_m), so this stays below the closest spacing of real regions
  max_region_distance_m: 0.85  # regions farther from the base are out of reach (m)
  fused_replaces_m: 0.25  # a region's fused cloud replaces the detect depth this close to it (m)
  fused_covers_m: 0.03  # of that detect depth, only what lies this close to a surface the scan saw, inside one of its accepted views' images, is replaced; the rest (outside the scan's view: the top of a cane taller than the scan looked) stays in the planning scene (m)
  fused_seen_views: 2  # detect depth within fused_replaces_m that this many of the scan's accepted views looked through (within the fusion's depth range: empty, or on the surface they saw) is replaced too: the detect frames' noisier depth leaves stray voxels beside the canes that block the jaws (0: off)
  fused_free_views: 6  # a point of a region's fused cloud that this many of the scan's accepted views looked straight past (their depth beyond it by fused_free_margin_m, or none) is left out of the planning scene: mixed pixels at the organs' edges and depth noise, which block the jaws' way between neighbouring canes (0: keep every point); with planning.scan_surface.method tsdf, the points the surface leaves are dropped when any view looked past them
  fused_free_margin_m: 0.005  # a view looked past a point when its depth there lies this far beyond it (m)
  fused_seen_margin_m: 0.01  # a scan view looked through a point when its depth at the point's pixel reaches at least this close in front of it (m)
  min_fused_views: 6  # fusion must accept this many views, else rescan
  max_rescans: 1  # rescans with a wider pattern before the region is given up
  rescan_scale: 1.6  # pattern scale factor of each rescan
  max_plan_attempts: 3  # plan a cut: best pose, next pose, sampling transits
  max_exec_replans: 2  # re-plans after an aborted execution
  max_jam_retries: 1  # retract and retry after a shears jam before skipping
  max_region_attempts: 2  # attempts of a region's scan and rules before it is skipped (its cuts are never retried)
  region_match_m: 0.06  # the rules plan the fused region whose origin is closest to the detected target along the row, when it is this close (m)
  duplicate_region_m: 0.025  # a fused region whose root grows this close to one already planned is the same region detected twice and is not pruned again (m)
  found_region_radius_m: 0.18  # a region root of a scan's plant graph this close to the scan's target that no detection accounts for becomes a region of the mission (0: never) (m)
  max_found_regions: 4  # regions added from scans at most, per mission
  cut_window_margin_m: 0.005  # a cut slid along its organ to find a collision-free pose stays this far inside the rules' bounds (the node or base it is placed between) (m)
  defer_blocked_cuts: true  # a cut no plan reaches is tried once more after the region's later cuts (they may remove what blocks it)
  follow_up_scans: true  # when the rules ask for it (a kept cane's node N + 1 not seen, its seen end close above node N: ``rules.placement.follow_up_within_m``), scan the region again centred on the cane's seen end and place its cut from what both scans show; a follow-up that cannot be planned or fused leaves the first plan
  second_look_scans: true  # when the rules ask for it (a second cut dropped: no point of its span clears the kept cane, ``rules.placement.second_look_scale``), scan the region again with the pattern that many times wider and plan it again from both scans, before any follow-up; a second look that cannot be planned, executed or fused leaves the first plan
  look_after_cut: true  # after each cut, one depth frame from where the shears are (LookAtCut): the wood the plant model says the cut removed leaves the planning scene only where that frame sees past it; false: by the model alone, which forgets a spur growing from just below the cut that the model took for part of what fell
  sequential_cuts: true  # go cut to cut (plan_to_cut_sequential); false: back to detect after every cut, as the thesis did
  segmentation_noise: thesis  # the simulator's oracle segmenter: perfect or thesis-level noise
sim:  # The simulated vineyard and the kinematic fake.
  seed: 0  # seed of the procedural vine and of every random choice
  vine: null  # path of a YAML vine; null for a procedural vine
  procedural:  # Parameters of the seeded procedural vine generator (lengths in m, diameters in mm).
    wire_height_m: 0.9  # trellis wire height above the ground (m)
    sides: 1  # cordon sides from the trunk: 1 unilateral, 2 bilateral
    regions_per_side: [4, 8]  # pruning regions on each side [min, max]
    region_spacing_m: [0.09, 0.2]  # distance between neighbouring regions (m)
    close_pair_probability: 0.12  # chance a region crowds its neighbour
    cordon_diameter_mm: [40.0, 60.0]  # cordon diameter (mm)
    location_weights: [0.65, 0.2, 0.15]  # relative frequency of dorsal, intermediate, ventral regions
    root_weights: [0.55, 0.25, 0.2]  # relative frequency of spur, arm, new-cane region roots
    canes_per_region: [1, 4]  # canes in a region [min, max]
    cane_diameter_mm: [4.0, 20.0]  # cane diameter at its base (mm)
    basal_cane_diameter_mm: [5.0, 19.0]  # diameter of the region's basal cane (mm)
    cane_length_m: [0.22, 0.5]  # cane length (m)
    node_spacing_m: [0.04, 0.1]  # distance between successive nodes (m)
    first_node_m: [0.015, 0.04]  # arc length from where a cane leaves its parent's wood to its first node (m)
    bud_gap_m: 0.01  # least distance between the canes growing along one spur or arm (m; closer when the spur is too short to hold them)
    spur_length_m: [0.025, 0.06]  # spur length (m)
    spur_diameter_mm: [10.0, 16.0]  # spur diameter (mm)
    arm_length_m: [0.06, 0.14]  # arm length (m)
    arm_diameter_mm: [15.0, 24.0]  # arm diameter (mm)
    leaning_probability: 0.2  # chance a cane leans 30-60 deg
    downward_probability: 0.08  # chance a cane grows downward
    crossing_probability: 0.12  # chance a cane leans onto its neighbour
  truth:  # Thresholds that turn true geometry into region truth (thesis eqs. 4.1 and 4.2).
    alpha_dorsal_deg: 120.0  # arc on top of the cordon that is dorsal
    alpha_ventral_deg: 120.0  # arc under the cordon that is ventral
    alpha_lateral_deg: 30.0  # max lean along the row for vertical
    alpha_cross_deg: 30.0  # max lean across the row for vertical
    vigour_from_m: 0.01  # vigour is the mean diameter from here (m)
    vigour_to_m: 0.06  # ... to here along the basal cane (m)
  expert:  # How finely the simulated expert tells a region's true measurements from the decision table's thresholds.
    vigour_tolerance_mm: 0.25  # a basal cane's vigour this close to an edge of the vigour band (mm)
    angle_tolerance_deg: 1.0  # a verticality angle (eq. 4.2, lateral or cross) this close to its alpha (deg)
    spacing_tolerance_m: 0.003  # a new region's spacing this close to spacing_threshold_m (m)
    span_tolerance_m: 0.002  # a parent spanning less than min_parent_span_m plus this above the kept cane: the second cut may be made or not (m)
  camera:  # The simulated D405 (colour-aligned depth).
    width: 848  # image width (px)
    height: 480  # image height (px)
    hfov_deg: 87.0  # horizontal field of view (deg)
    min_range_m: 0.07  # closest valid depth (m)
    max_range_m: 1.5  # farthest depth reported (m)
    frame_period_s: 0.033  # time between frames (s)
    max_age_s: 0.5  # frames older than this at capture are refused as stale, as the ROS 2 camera refuses them (s; the slow_camera fault)
  depth_noise:  # D405-like depth noise; ``enabled: false`` gives perfect depth.
    enabled: true  # apply the noise model
    sigma_at_half_m: 0.01  # depth std-dev at 0.5 m (m); grows as z^2
    grazing_cos: 0.15  # |cos| of view angle below which depth is lost
    grazing_drop_p: 0.7  # chance a grazing pixel has no depth
    thin_px: 1.5  # organs thinner than this (px diameter) lose depth
    thin_drop_p: 0.5  # chance a thin-organ pixel has no depth
    edge_jump_m: 0.02  # depth step that makes an edge (m)
    flying_p: 0.3  # chance an edge pixel becomes a flying pixel
  arm:  # The kinematic fake arm.
    step_s: 0.01  # simulation step (s)
    collision_check_s: 0.02  # time between collision checks (s)
    limit_tolerance: 0.02  # relative slack before a limit violation
    joint_state_timeout_s: 0.2  # joint states older than this make the arm's health report them lost, as the ROS 2 adapter's watchdog does (s; the joint_states_stale fault)
  shears:  # The fake shears' referee: what counts as an organ between the blades.
    cut_tolerance_m: 0.008  # blade centre to organ surface to cut (m)
  base:  # Where the robot base stands (base_link in world).
    xyz_m: [0.0, -0.42, 0.5]  # base_link origin in world (m); cordon runs at y = 0
    yaw_deg: 90.0  # base_link x axis heading (deg from world x)
  realtime: false  # pace the simulated clock to wall time
  faults: []  # injected faults, e.g. 'shears_jam@p=0.2'
report_dir: null  # where missions write their report (null: none)
