# The slope, sphere and contact law of the YADE-made test corpus (tests/data/yade_corpus/): a 16 m
# highwall in two 70° faces with a 4 m bench at 8 m, over a 80 m toe floor dipping 2° away from
# the wall, written out as facets (make_corpus.py gives YADE the same facets, read from this file).
# A 0.25 m rock sphere released three ways at t = 0: dropped from rest just off the crest (drop),
# rolled off the crest (roll_off) and thrown out over the bench (throw). Linear law with a viscous
# normal dashpot and no local damping, as YADE's FrictViscoMat run (kn, kt, friction,
# restitution and the time step matched there: 5e-5 s, 86 steps per contact). YADE's law keeps
# friction on while the dashpot pulls at the end of an impact (|F_t| <= tan(phi) |F_n|):
# friction_while_pulling says the same here (benchmarks/yade_impact.py measures what it changes).
scenario: yade-highwall
duration: 8.5
timestep: {dt: 5.0e-5}
materials:
  rock: {density: 2650}
contacts:
  block-slope: {kn: 1.0e8, kt_over_kn: 0.3, friction_deg: 30, friction_while_pulling: true,
                damping: {restitution: 0.4}}
slope:
  facets:
    vertices: [[-4, -12, 16], [-4, 12, 16], [0, -12, 16], [0, 12, 16], [2.9118, -12, 8], [2.9118, 12, 8],
               [6.9118, -12, 8], [6.9118, 12, 8], [9.8235, -12, 0], [9.8235, 12, 0],
               [90, -12, -2.7998], [90, 12, -2.7998]]
    triangles: [[0, 2, 3], [0, 3, 1], [2, 4, 5], [2, 5, 3], [4, 6, 7], [4, 7, 5], [6, 8, 9], [6, 9, 7],
                [8, 10, 11], [8, 11, 9]]
blocks:
  - name: ball
    shape: {kind: sphere, radius: 0.25}
    material: rock
    tests:
      - {name: drop, position: [0.6, -6.0, 16.8], velocity: [0, 0, 0]}
      - {name: roll_off, position: [-1.5, 0.0, 16.25], velocity: [3.0, 0, 0], angular_velocity: [0, 12.0, 0]}
      - {name: throw, position: [-1.0, 6.0, 16.5], velocity: [6.0, 0, 2.0]}
output: {every: 0.02}
