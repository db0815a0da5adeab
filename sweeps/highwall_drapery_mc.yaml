# Monte Carlo of the release behind the drapery of highwall_drapery.yaml: where along the crest the
# block breaks loose (y0, in the middle of the 12 m panel: y in [-6, 6]) and how fast it topples
# off the face (vx). The release stays at the face just below the crest, behind the mesh, which is laid
# over the block: every y0 has its own installation (the mesh settles over the block there: ~30 s
# of the ~100 s of a run on one core, see README, "Drapery efficiency"); vx alone would share one
# installation. The release orientation is fixed (a random one cut into the face by 1 mm for 1 of 6 seeds tried). The twin
# without the drapery is highwall_no_drapery_mc.yaml (the same draws).
#   tdem sweep sweeps/highwall_drapery_mc.yaml --out runs/mc_with --workers 0
sweep: highwall-drapery-mc
scenario: ../scenarios/highwall_drapery.yaml
method: latin_hypercube
samples: 24
seed: 2014
vary:
  - {key: blocks.0.release.position.1, name: y0, distribution: {kind: uniform, min: -1.5, max: 1.5}}
  - {key: blocks.0.release.velocity.0, name: vx, distribution: {kind: uniform, min: 0.5, max: 2.0}}
batch: 1
outputs: {csv: true, plots: true}
