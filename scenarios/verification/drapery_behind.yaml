# The drapery's effect, small enough for the test suite: a block toppling off the crest of an 8 m
# highwall (1.5 m/s outward) behind a 3 m wide square mesh of 0.25 m that hangs over the face, and
# a gauge 1 m above the toe. The mesh is the coarse equivalent of 8x10 double-twisted mesh: its
# wires follow the 8x10 panel's tensile test (curve_units: force_per_width, from `tdem mesh-test`).
# tests/test_drapery_effect.py runs it, its twin without the drapery (the same file with the
# `drapery` section removed), and the same mesh made of straight steel wire (the wire's own curve).
# The full-size case is scenarios/highwall_drapery.yaml.
scenario: drapery-behind
duration: 3.0
timestep: {safety: 0.4}      # the mesh nodes set dt; 0.4 of the critical step is stable and halves the cost
materials: {rock: {density: 2650}}
groups: {block: {local_damping: 0.0}, drapery: {local_damping: 0.2}}
contacts:
  block-slope: {kn: 5.0e7, friction_deg: 32, damping: {restitution: 0.4}}
  block-drapery: {kn: 1.0e6, friction_deg: 30, damping: {restitution: 0.3}}
  drapery-slope: {kn: 5.0e5, friction_deg: 35, damping: {restitution: 0.3}}
slope:
  generate: {kind: highwall, height: 8, face_angle_deg: 72, width: 6, crest_length: 3, toe_length: 8, facet_size: 1.0}
drapery:
  pattern: square
  opening: 0.25
  wire:
    diameter: 5.3e-3           # m: sets the nodes' mass (1.4 kg/m^2, as 8x10 mesh)
    curve_units: force_per_width
    curve: [[0.1073, 4445], [0.1698, 22224], [0.2644, 33336], [0.3240, 40003], [0.3948, 44447]]
  cover: {width: 3.0, top_x: -1.0}
  node_radius: 0.02
  offset: 0.05
  install: {kinetic_threshold: 1.0e-3, max_time: 1.0}
blocks:
  - name: b1
    shape: {kind: sphere, radius: 0.3}
    material: rock
    release: {position: [0.48, 0.0, 7.55], velocity: [1.5, 0, 0]}   # at the face, behind the mesh
gauges:
  - {name: toe, plane: {point: [0, 0, 1.0], normal: [0, 0, -1]}}
stop: {when: [at_rest, past_gauge, left_domain], gauge: toe}
output: {every: 0.01}
