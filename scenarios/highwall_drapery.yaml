# A 24 m benched highwall with a drapery over its face, and a block that breaks loose at the crest
# behind the mesh (between mesh and rock) and topples off the face at 1 m/s, as in the field tests
# behind Thoeni et al. (2014). The twin without the drapery is highwall_no_drapery.yaml.
#
# The model is a 20 m wide slice of the highwall (y in [-10, 10]) and the panel covers its middle
# 12 m (y in [-6, 6]): 4.5 m of mesh beyond the releases of the Monte Carlo (y0 in [-1.5, 1.5],
# sweeps/highwall_drapery_mc.yaml) on either side, and 4 m of bare slope beyond the panel's edges,
# so that a block the mesh carries sideways along the bench, or one that gets out past the panel's
# edge, is still on the slope. (Until issue 15 the slice was 10 m wide and the panel 7 m: the
# block, carried along the bench by the mesh, went past the panel's edge and left the model over
# the bench's side at 6.6 s; a slice not much wider than the panel cannot show that outcome.)
#
# The drapery is a coarse *equivalent* mesh: a square mesh of 0.4 m whose wires follow the tensile
# test of the 8x10 double-twisted hexagonal mesh (2.7 mm wire, the wire curve of Thoeni et al.
# 2014) as tdem models it by default: hexagons of D = 0.08 m, H = 0.16 m, 0.04 m twists (the
# proportions of Thoeni et al. 2013, YADE's hexaNet), WirePM's double twist (lambda_eps 0.4,
# lambda_k 0.66), a straight selvedge, as a whole panel (curve_units: force_per_width), from
#   tdem mesh-test scenarios/highwall_drapery.yaml --set drapery.pattern=hexagonal
#     --set drapery.opening=0.08 --set drapery.wire.diameter=2.7e-3 --set drapery.wire.curve_units=stress
#     --set 'drapery.wire.curve=[[0.0019,2.5e8],[0.0192,3.22e8],[0.05,3.83e8],[0.35,5.66e8]]'
# (28.4 kN/m at 8.8 % strain; the same model of YADE's own example net reproduces YADE's curve,
# tests/test_yade_net_tensile.py). It has ~1/40 of the real mesh's nodes, with the real mesh's
# strength and compliance. (Earlier curves: 32.6 kN/m at 7.8 % from YADE's example net, with its
# 3.4 mm edge wire and 7-point wire curve; 44 kN/m at 39 % from tdem's old two-section model.)
# For the real mesh itself use
#   --set drapery.pattern=hexagonal --set drapery.opening=0.08 --set drapery.wire.diameter=2.7e-3
#   --set drapery.wire.curve_units=stress
#   --set 'drapery.wire.curve=[[0.0019,2.5e8],[0.0192,3.22e8],[0.05,3.83e8],[0.35,5.66e8]]'
# (about 0.1 million nodes and 0.16 million wires here: see benchmarks/bench_drapery.py for what
# that costs).
#
# The mesh is laid taut (drapery.lay): it spans the bench from the crest edge towards the bench's
# outer edge, and is lifted over the block so the block starts between mesh and rock. Blocks touch
# the mesh along its wires (drapery.block_contact: wires).
scenario: highwall-drapery
description: >
  Block of ~1.1 m (clump of 7 spheres, 2650 kg/m^3) toppling off the crest of a 24 m, 72 deg
  highwall with a 3 m bench at 12 m (a 20 m wide slice), behind a 12 m wide drapery anchored 1.5 m
  behind the crest.
gravity: [0, 0, -9.81]
duration: 9.0                    # s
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
    width: 20.0                  # m, y in [-10, 10]
    crest_length: 4.0
    toe_length: 12.0
    benches: [{at: 12.0, width: 3.0}]
    facet_size: 1.0
drapery:
  pattern: square
  opening: 0.4                   # m
  wire:
    diameter: 6.7e-3             # m: the section sets the nodes' mass (1.4 kg/m^2, as 8x10 mesh)
    curve_units: force_per_width # the 8x10 panel's tensile test [strain, N per m of width]
    curve: [[0.001862, 2840], [0.01702, 14198], [0.03495, 21297], [0.06315, 25556], [0.08751, 28396]]
  cover: {width: 12.0, center_y: 0.0, top_x: -1.5}  # m: y in [-6, 6], down to the toe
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
      velocity: [1.0, 0.0, 0.0]       # m/s: toppling off the face
gauges:
  - {name: toe, plane: {point: [0, 0, 1.0], normal: [0, 0, -1]}}   # 1 m above the toe floor
stop: {when: [at_rest, left_domain]}
output: {every: 0.01}
