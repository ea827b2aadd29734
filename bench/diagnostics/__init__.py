"""Diagnosis scripts behind figures in docs/benchmarks.md and docs/rules.md, each run as
``python -m bench.diagnostics.NAME ARGS`` (``--help`` lists its arguments; ``tests/bench/test_diagnostics.py`` runs each):

- ``detect_coverage``: how much of each simulated vine the detect poses put in the planning scene;
- ``blocked_cuts``: why a mission's cuts found no collision-free pose: the perceived planning scene against the true vine;
- ``scan_filter``: what the planning scene makes of each scan (the raw points, the ``mission.fused_free_views`` filter, the
  TSDF surface of ``planning.scan_surface``), scan by scan, against the true vine;
- ``mission_regions``: every scored region of the mission benchmark's vines, its category and what happened to its cuts;
- ``rules_regions``: the expert's and the perceived view of regions of ``vineprune eval rules``, side by side;
- ``rules_margins``: the regions of ``eval rules`` whose true measurements lie near a threshold of the expert's table;
- ``vigour``: the mask-width vigour's error against the true vigour for other settings, from the same samples;
- ``emergence``: where canes are measured to emerge from their spur or arm, by each cue, against the truth;
- ``collisions``: each referee collision of a mission replayed against the plan and the planning world that made it.

They watch the code through its observer points (``planning.tasks.add_task_observer``,
``sim_hw.world.SimWorld.add_collision_observer``, ``perception.rules.add_vigour_observer``,
``planning.surface.observing_scan_surface``) and its public accessors, and take them out again when they return.
Each module's ``main(argv)`` parses ``argv`` (default: the command line).
"""
