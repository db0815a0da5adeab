# Field-campaign style: three named drop tests of one clump down the 24 m highwall, read from a
# mesh file (data/highwall_24m.obj: the generated wall of highwall_rockfall.yaml, its facets in
# OBJ objects crest, face, bench, toe). The toe ground is its own region with a softer contact.
scenario: mesh-slope-tests
duration: 6.0
timestep: {safety: 0.2}
materials:
  rock: {density: 2650}
contacts:
  block-slope: {kn: 5.0e7, friction_deg: 32, damping: {restitution: 0.4}}
  block-toe:   {kn: 2.0e7, friction_deg: 38, damping: {restitution: 0.2}}   # soil at the toe
slope:
  mesh: data/highwall_24m.obj
  regions:
    - {group: toe, part: toe}
blocks:
  - name: b1
    shape:
      kind: clump
      spheres: [[0, 0, 0, 0.15], [0.12, 0, 0, 0.13], [-0.12, 0.02, 0, 0.12], [0, 0.11, 0.02, 0.12]]
    material: rock
    tests:
      - {name: T1, position: [0.3, -4.0, 24.5], velocity: [1.0, 0, 0]}
      - {name: T2, position: [0.3, 0.0, 24.5], velocity: [1.5, 0, 0], angular_velocity: [0, 2, 0]}
      - {name: T3, position: [0.3, 4.0, 24.5], velocity: [0.5, 0, 0], random_orientation: true}
gauges:
  - {name: face_foot, polyline: [[10.8, -10], [10.8, 10]]}    # the foot of the face (toe line)
  - {name: ditch, plane: {point: [16, 0, 0], normal: [1, 0, 0]}}
stop: {when: [at_rest, left_domain]}
output: {every: 0.01}
