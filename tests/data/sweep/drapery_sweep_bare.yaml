# drapery_sweep.yaml without the drapery (drapery=null removes the section).
sweep: drapery-test-bare
scenario: ../../../scenarios/verification/drapery_small.yaml
set:
  - duration=0.15
  - drapery.install.kinetic_threshold=1.0e3           # a quick, loose install
  - blocks.0.release.position=[-0.4, 0.0, 8.27]    # on the crest, under the mesh laid over it
  - 'gauges=[{name: drop, plane: {point: [-0.35, 0, 0], normal: [1, 0, 0]}}]'   # rolling out towards the edge
  - drapery=null                                      # last: removes the whole section
vary:
  - {key: blocks.0.release.velocity.0, name: vx, values: [0.5, 2.0]}
outputs: {plots: true}
