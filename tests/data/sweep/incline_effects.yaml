# The sweep tests' incline with one effect per hook (body force, contact torque, contact
# damping), whose values incline_effects_sweep.yaml varies per run.
scenario: sweep-incline-effects
duration: 1.0
timestep: {safety: 0.2}
materials:
  rock: {density: 2650}
contacts:
  block-slope: {kn: 1.0e7, kt_over_kn: 0.3, friction_deg: 30, damping: {restitution: 0.5}}
slope:
  generate: {kind: incline, angle_deg: 25, length: 8.0, width: 4.0, facet_size: 2.0}
blocks:
  - name: ball
    shape: {kind: sphere, radius: 0.2}
    material: rock
    release: {position: [-2.0, 0.0, 1.6], velocity: [1.0, 0.0, 0.0]}
gauges:
  - name: toe
    plane: {point: [0.0, 0, 0], normal: [1, 0, 0]}
effects:
  air_drag: {cd: 0.5}
  rolling_resistance: {coefficient: 0.05}
  velocity_restitution: {exponent: 0.2}
output: {every: 0.01}
stop: {when: [past_gauge, at_rest], gauge: toe}   # runs end at different times within a batch
