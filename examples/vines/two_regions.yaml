# A small hand-written vine: one cordon, a spur region and a new-cane region.
# World frame: x along the row, y away from the robot, z up, ground at z = 0. Lengths in m, radii in mm.
name: two_regions
wire: {height_m: 0.90, radius_m: 0.0015, x_range_m: [-0.6, 0.6]}
posts: [-0.6, 0.6]          # x of the trellis posts (m); default: the ends of the wire
organs:
  - id: 1
    class: cordon             # no parent
    points: [[-0.45, 0, 0.0], [-0.45, 0, 0.85], [-0.42, 0, 0.925], [0.0, 0, 0.925], [0.40, 0, 0.92]]
    radius_mm: 24             # one value for every point, or one per point
  - id: 2
    class: spur               # region 1: a spur on top of the cordon (dorsal)
    parent: 1                 # attached where its first point is closest to the parent
    points: [[-0.10, 0, 0.925], [-0.10, 0, 0.965], [-0.098, 0, 0.985]]
    radius_mm: [6.5, 6.0, 5.5]
  - id: 3
    class: cane               # the basal cane of region 1
    parent: 2
    points: [[-0.10, 0, 0.97], [-0.095, -0.005, 1.05], [-0.09, -0.01, 1.15], [-0.085, -0.012, 1.28]]
    radius_mm: [5.0, 4.6, 4.0, 3.2]
  - {id: 4, class: node, parent: 3, at_m: 0.03}    # nodes: arc length from the cane origin (m)
  - {id: 5, class: node, parent: 3, at_m: 0.09}
  - {id: 6, class: node, parent: 3, at_m: 0.16}
  - {id: 7, class: node, parent: 3, at_m: 0.24}
  - id: 8
    class: cane               # a second cane higher on the spur
    parent: 2
    points: [[-0.099, 0, 0.983], [-0.12, 0, 1.06], [-0.15, 0.01, 1.16]]
    radius_mm: [4.0, 3.5, 3.0]
  - {id: 9, class: node, parent: 8, at_m: 0.04}
  - {id: 10, class: node, parent: 8, at_m: 0.11}
  - id: 11
    class: cane               # region 2: a new cane straight from the cordon
    parent: 1
    points: [[0.15, 0, 0.925], [0.152, 0, 1.0], [0.16, 0.005, 1.12], [0.17, 0.01, 1.25]]
    radius_mm: [4.5, 4.2, 3.6, 3.0]
  - {id: 12, class: node, parent: 11, at_m: 0.05}
  - {id: 13, class: node, parent: 11, at_m: 0.12}
  - {id: 14, class: node, parent: 11, at_m: 0.2}
