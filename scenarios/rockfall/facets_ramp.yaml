# Explicit facets: a 10 m ramp dipping 30° onto a flat run-out, four triangles written out; a
# sphere rolls down it and a gauge at the foot of the ramp records it.
scenario: facets-ramp
duration: 4.0
timestep: {safety: 0.2}
materials:
  rock: {density: 2650}
contacts:
  block-slope: {kn: 1.0e7, friction_deg: 30, damping: {restitution: 0.3}}
slope:
  facets:
    vertices: [[0, -2, 5], [8.66, -2, 0], [8.66, 2, 0], [0, 2, 5], [20, -2, 0], [20, 2, 0]]
    triangles: [[0, 1, 2], [0, 2, 3], [1, 4, 5], [1, 5, 2]]
blocks:
  - name: ball
    shape: {kind: sphere, radius: 0.25}
    material: rock
    release: {position: [1.0, 0, 4.75], velocity: [0.5, 0, 0]}
gauges:
  - {name: foot, plane: {point: [8.66, 0, 0], normal: [1, 0, 0]}}
stop: {when: [past_gauge], gauge: foot}
output: {every: 0.01}
