sweep: incline-effects
scenario: incline_effects.yaml
method: latin_hypercube
samples: 3
seed: 7
vary:
  - key: blocks.0.release.velocity.0
    name: vx
    distribution: {kind: uniform, min: 0.5, max: 3.0}
  # effect values: each run's bodies with their own in a batch (tdem.effects.base.Effect.set_for)
  - key: effects.air_drag.cd
    name: cd
    values: [0.0, 1.5, 3.0]
  - key: effects.rolling_resistance.coefficient
    name: mu_r
    values: [0.0, 0.05, 0.15]
  - key: effects.velocity_restitution.exponent
    name: ev
    values: [0.0, 0.3, 0.6]
points:
  - {name: toe_centre, position: [0.5, 0.0], radius: 0.6}
batch: 3
outputs: {plots: false}
