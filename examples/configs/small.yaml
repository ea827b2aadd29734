# A quick configuration for trying things out and for side-by-side benchmarks: half-size frames,
# 2-3 pruning regions, one detect pose. Everything else as in config/default.yaml.
sim:
  camera: {width: 424, height: 240}
  procedural: {regions_per_side: [2, 3]}
mission:
  detect_yaw_offsets_rad: [0.0]
