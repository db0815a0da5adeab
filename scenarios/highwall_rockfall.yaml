# A 0.5 m rock (a clump of 8 overlapping spheres) released at the crest of a 24 m benched
# highwall; it falls down the 72° face, hits the bench or the face, and bounces to the toe.
scenario: highwall-rockfall
description: >
  Single block released just beyond the crest of a generated 24 m highwall (72° face, one 3 m
  bench at 12 m), undamped block, linear contact with restitution 0.4 and 32° friction.
gravity: [0, 0, -9.81]
duration: 8.0                    # s: free fall alone takes ~2.2 s; bounces and the run-out on the toe
timestep: {safety: 0.2}          # m = 89 kg, kn = 5e7 N/m: critical step ~0.65 ms (rotation), dt ~ 0.13 ms
materials:
  rock: {density: 2650}          # kg/m^3
groups:
  block: {local_damping: 0.0}    # the falling block is left undamped (Thoeni et al. 2014)
contacts:
  block-slope: {law: linear, kn: 5.0e7, kt_over_kn: 0.3, friction_deg: 32, damping: {restitution: 0.4}}
slope:
  group: slope
  generate:
    kind: highwall
    height: 24.0                 # m
    face_angle_deg: 72
    width: 20.0                  # m, y in [-10, 10]
    crest_length: 5.0            # m behind the crest edge (x < 0)
    toe_length: 15.0             # m of toe ground
    benches: [{at: 12.0, width: 3.0}]
    facet_size: 2.0              # m
blocks:
  - name: b1
    shape:
      kind: clump                # ~0.5 m across, [x, y, z, r] in m
      spheres:
        - [0.00, 0.00, 0.00, 0.15]
        - [0.12, 0.00, 0.00, 0.13]
        - [-0.12, 0.02, 0.00, 0.12]
        - [0.00, 0.11, 0.02, 0.12]
        - [0.00, -0.10, 0.00, 0.12]
        - [0.02, 0.00, 0.10, 0.12]
        - [0.00, 0.00, -0.10, 0.12]
        - [0.10, 0.08, 0.06, 0.10]
    material: rock
    group: block
    release:
      position: [0.3, 0.0, 24.5]  # m: just beyond the crest edge (x = 0), 0.5 m above crest level
      velocity: [1.0, 0.0, 0.0]   # m/s, pushed off the crest
      angular_velocity: [0, 0, 0]
      orientation_deg: [0, 0, 0]
effects: {}
output: {every: 0.01}            # s
