# A 24 m benched highwall with a drapery over its face, and a block that breaks loose at the crest
# behind the mesh (between mesh and rock), as in the field tests behind Thoeni et al. (2014).
#
# The drapery here is a coarse *equivalent* mesh: a square mesh of 0.4 m with 6.7 mm wire, which
# carries about the 50 kN/m of a real 8x10 double-twisted mesh (2.7 mm wire) but has ~1/40 of its
# nodes, so the Quick start runs in minutes on two cores. For the real 8x10 hexagonal mesh use
#   --set drapery.pattern=hexagonal --set drapery.opening=0.08 --set drapery.wire.diameter=2.7e-3
# (about 0.25 million nodes and wires here: see benchmarks/bench_drapery.py for what that costs).
# The twin without the drapery is highwall_no_drapery.yaml.
#
# The mesh is laid taut (drapery.lay): it spans the bench like a string from the crest edge to the
# bench's outer edge, and is lifted over the block so the block starts between mesh and rock. Blocks
# touch the mesh along its wires (drapery.block_contact: wires). What this run shows, measured: the
# block drops about a metre into the mesh just below the crest and is held there (the wires around it
# take up to ~14 kN); the twin without drapery reaches the toe. A block that travels down behind the
# mesh to the toe, as in the field tests behind the paper, is NOT reproduced by this coarse mesh.
scenario: highwall-drapery
description: >
  Block of ~1.1 m (clump of 7 spheres, 2650 kg/m^3) released at the crest of a 24 m, 72 deg
  highwall with a 3 m bench at 12 m, behind a 5 m wide drapery anchored 1.5 m behind the crest.
gravity: [0, 0, -9.81]
duration: 7.0                    # s
timestep: {safety: 0.2}
materials:
  rock: {density: 2650}          # kg/m^3
groups:
  block: {local_damping: 0.0}    # the falling block is undamped (as in the paper)
  drapery: {local_damping: 0.2}  # the mesh is damped at 0.2 (as in the paper)
contacts:
  block-slope:   {kn: 5.0e7, kt_over_kn: 0.3, friction_deg: 32, damping: {restitution: 0.4}}
  block-drapery: {kn: 2.0e6, kt_over_kn: 0.3, friction_deg: 30}
  drapery-slope: {kn: 1.0e6, kt_over_kn: 0.3, friction_deg: 35, damping: {restitution: 0.3}}
slope:
  generate:
    kind: highwall
    height: 24.0                 # m
    face_angle_deg: 72
    width: 8.0                   # m, y in [-4, 4]
    crest_length: 4.0
    toe_length: 12.0
    benches: [{at: 12.0, width: 3.0}]
    facet_size: 1.0
drapery:
  pattern: square
  opening: 0.4                   # m
  wire: {diameter: 6.7e-3, curve: [[0.0019, 2.5e8], [0.0192, 3.22e8], [0.05, 3.83e8], [0.35, 5.66e8]]}
  cover: {width: 5.0, center_y: 0.0, top_x: -1.5}   # down to the toe
  offset: 0.05                   # m above the rock; the panel is laid over the block behind it
  node_radius: 0.05
  anchors: {spacing: 1.0}
  install: {kinetic_threshold: 0.5, max_time: 6.0}   # J: ~0.07 m/s rms over the 200 kg mesh
blocks:
  - name: b1
    shape:
      kind: clump
      spheres:
        - [0.00, 0.00, 0.00, 0.40]
        - [0.28, 0.00, 0.00, 0.32]
        - [-0.28, 0.05, 0.00, 0.32]
        - [0.00, 0.28, 0.03, 0.32]
        - [0.00, -0.26, 0.00, 0.32]
        - [0.03, 0.00, 0.25, 0.30]
        - [0.00, 0.00, -0.25, 0.30]
    material: rock
    release:
      position: [0.845, 0.0, 23.35]   # m: at the face just below the crest edge, behind the mesh
      velocity: [0.0, 0.0, 0.0]
gauges:
  - {name: toe, plane: {point: [0, 0, 1.0], normal: [0, 0, -1]}}   # 1 m above the toe floor
stop: {when: [at_rest, left_domain]}
output: {every: 0.01}
