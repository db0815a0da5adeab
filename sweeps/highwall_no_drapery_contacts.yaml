# How much the toe hazard without the drapery hangs on the slope's contact values: the releases of
# highwall_no_drapery_mc.yaml with the block-slope friction angle and restitution drawn too. Runs
# that differ only in friction and dashpots step with one time step and share a world, each run's
# block with its own contact law (tdem/batch.py).
#   tdem sweep sweeps/highwall_no_drapery_contacts.yaml --out runs/mc_contacts --workers 0
sweep: highwall-no-drapery-contacts
scenario: ../scenarios/highwall_drapery.yaml
set: [drapery=null]
method: latin_hypercube
samples: 32
seed: 2014
vary:
  - {key: blocks.0.release.position.1, name: y0, distribution: {kind: uniform, min: -1.5, max: 1.5}}
  - {key: blocks.0.release.velocity.0, name: vx, distribution: {kind: uniform, min: 0.5, max: 2.0}}
  - {key: contacts.block-slope.friction_deg, name: phi, distribution: {kind: uniform, min: 25, max: 40}}
  - {key: contacts.block-slope.damping.restitution, name: e, distribution: {kind: uniform, min: 0.2, max: 0.6}}
batch: 16
outputs: {csv: true, plots: true}
