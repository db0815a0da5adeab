sweep: two-balls
scenario: two_balls.yaml
vary:
  - {key: blocks.1.release.velocity.0, name: vx, values: [2.0, 3.0, 4.0]}
batch: 3
