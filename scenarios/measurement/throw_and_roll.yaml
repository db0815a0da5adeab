# A 0.4 m rock sphere thrown down a 10° incline: 1.5 s of free flight, a few bounces, then it
# rolls. Used by the missing-physics tutorial (docs/tutorial-missing-physics.md) with the
# measured track scenarios/measurement/throw_and_roll_measured.csv.
scenario: throw-and-roll
duration: 4.0
timestep: {safety: 0.25}
materials:
  rock: {density: 2650}
contacts:
  block-slope: {kn: 2.0e6, kt_over_kn: 0.3, friction_deg: 35, damping: {ratio: 0.3}}
slope:
  generate: {kind: incline, angle_deg: 10, length: 44.0, width: 8.0, facet_size: 4.0}
blocks:
  - name: ball
    shape: {kind: sphere, radius: 0.2}
    material: rock
    release: {position: [-19.0, 0.0, 6.6], velocity: [7.0, 0.0, 4.0]}
gauges:   # arrival time, speed and kinetic energy are compared here (tdem compare)
  - {name: flight, plane: {point: [-12.0, 0, 0], normal: [1, 0, 0]}}   # crossed in free flight
  - {name: runout, plane: {point: [4.0, 0, 0], normal: [1, 0, 0]}}     # crossed rolling
output: {every: 0.01}
