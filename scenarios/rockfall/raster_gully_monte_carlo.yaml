# Scanned-style slope: a 1 m ESRI ASCII elevation grid (data/gully.asc, 30 m high with a gully and
# scanner noise) plus seeded roughness, and 12 Monte Carlo releases of a 0.3 m sphere along the
# crest, each 0.1 m above the ground it is drawn over. --set seed=N gives another set of releases.
scenario: raster-gully-monte-carlo
duration: 10.0
seed: 1
timestep: {safety: 0.2}
materials:
  rock: {density: 2650}
contacts:
  block-slope: {kn: 2.0e7, friction_deg: 35, damping: {restitution: 0.35}}
slope:
  grid: {file: data/gully.asc, coarsen: 1}
  roughness: {amplitude: 0.05, correlation_length: 2.0, seed: 3}
blocks:
  - name: s
    shape: {kind: sphere, radius: 0.3}
    material: rock
    monte_carlo:
      count: 12
      line: [[1.5, -8.0, 0.0], [1.5, 8.0, 0.0]]
      clearance: 0.1
      velocity: {min: [0.5, -0.2, 0.0], max: [1.5, 0.2, 0.0]}
      size_scale: {min: 0.8, max: 1.2}
gauges:
  - {name: toe, polyline: [[30, -12], [30, 12]]}
stop: {when: [at_rest, left_domain], domain_margin: 0.5}
output: {every: 0.01}
