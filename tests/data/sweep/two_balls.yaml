# Two balls on the sweep incline, the back one rolling into the front one (a block-block contact law).
scenario: two-balls
duration: 1.0
timestep: {safety: 0.2}
materials:
  rock: {density: 2650}
contacts:
  block-slope: {kn: 1.0e7, kt_over_kn: 0.3, friction_deg: 30, damping: {restitution: 0.5}}
  block-block: {kn: 1.0e7, kt_over_kn: 0.3, friction_deg: 30, damping: {restitution: 0.5}}
slope:
  generate: {kind: incline, angle_deg: 25, length: 8.0, width: 4.0, facet_size: 2.0}
blocks:
  - name: front
    shape: {kind: sphere, radius: 0.2}
    material: rock
    release: {position: [-1.5, 0.0, 1.3], velocity: [0.0, 0.0, 0.0]}
  - name: back
    shape: {kind: sphere, radius: 0.2}
    material: rock
    release: {position: [-2.5, 0.0, 1.8], velocity: [3.0, 0.0, 0.0]}
output: {every: 0.01}
