# highwall_drapery_mc.yaml without the drapery (drapery=null removes the section): the same slope,
# block and draws of the release.
#   tdem sweep sweeps/highwall_no_drapery_mc.yaml --out runs/mc_without --workers 0
sweep: highwall-no-drapery-mc
scenario: ../scenarios/highwall_drapery.yaml
set: [drapery=null]
method: latin_hypercube
samples: 24
seed: 2014
vary:
  - {key: blocks.0.release.position.1, name: y0, distribution: {kind: uniform, min: -1.5, max: 1.5}}
  - {key: blocks.0.release.velocity.0, name: vx, distribution: {kind: uniform, min: 0.5, max: 2.0}}
batch: 16
outputs: {csv: true, plots: true}
