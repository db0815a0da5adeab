# The twin of highwall_drapery.yaml without the drapery: the same slope and block, released at the
# same place, so that the drapery's effect can be seen.
scenario: highwall-no-drapery
description: >
  Block of ~1.1 m (clump of 7 spheres, 2650 kg/m^3) toppling off the crest of a 24 m, 72 deg
  highwall with a 3 m bench at 12 m (a 20 m wide slice), with no drapery.
gravity: [0, 0, -9.81]
duration: 9.0                    # s
timestep: {safety: 0.2}
materials:
  rock: {density: 2650}          # kg/m^3
groups:
  block: {local_damping: 0.0}    # the falling block is undamped (as in the paper)
contacts:
  block-slope:   {kn: 5.0e7, kt_over_kn: 0.3, friction_deg: 32, damping: {restitution: 0.4}}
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
      position: [0.845, 0.0, 23.35]   # m: at the face just below the crest edge
      velocity: [1.0, 0.0, 0.0]       # m/s: toppling off the face
gauges:
  - {name: toe, plane: {point: [0, 0, 1.0], normal: [0, 0, -1]}}   # 1 m above the toe floor
stop: {when: [at_rest, left_domain]}
output: {every: 0.01}
