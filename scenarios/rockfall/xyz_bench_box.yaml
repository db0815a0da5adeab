# An XYZ point grid (data/bench.xyz: a face, a 2 m bench and toe ground, 0.5 m spacing) coarsened
# to 1 m, with the ground below 0.5 m as its own region; an elongated, flat box block released at a
# random orientation.
scenario: xyz-bench-box
duration: 5.0
seed: 4
timestep: {safety: 0.2}
materials:
  rock: {density: 2600}
contacts:
  block-slope:  {kn: 2.0e7, friction_deg: 32, damping: {restitution: 0.3}}
  block-ground: {kn: 1.0e7, friction_deg: 40, damping: {restitution: 0.15}}
slope:
  grid: {file: data/bench.xyz, coarsen: 2}
  regions:
    - {group: ground, elevation: [-1.0, 0.5]}
blocks:
  - name: slab
    shape: {kind: box, size: [0.9, 0.45, 0.25], sphere_radius: 0.1}
    material: rock
    release: {position: [0.5, 0.0, 9.0], velocity: [1.0, 0, 0], random_orientation: true}
gauges:
  - {name: bench_edge, plane: {point: [6.0, 0, 0], normal: [1, 0, 0]}}
stop: {when: [at_rest, left_domain]}
output: {every: 0.01}
