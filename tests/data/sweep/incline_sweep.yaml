sweep: incline-test
scenario: incline.yaml
method: latin_hypercube
samples: 3
seed: 7
vary:
  - key: blocks.0.release.velocity.0
    name: vx
    distribution: {kind: uniform, min: 0.5, max: 3.0}
  - key: blocks.0.release.position.1
    name: y0
    values: [-1.0, 0.0, 1.0]
  # contact values too: each run's block in a group of its own in the batch (tdem.batch)
  - key: contacts.block-slope.friction_deg
    name: phi
    values: [20, 30, 40]
  - key: contacts.block-slope.damping.restitution
    name: e
    values: [0.3, 0.5, 0.7]
points:
  - {name: toe_centre, position: [0.5, 0.0], radius: 0.6}
batch: 3
outputs: {csv: true, plots: true}
