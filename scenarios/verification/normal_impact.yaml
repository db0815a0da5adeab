# Normal impact on a flat facet. A sphere (r = 0.1 m, m = 2650·4/3·pi·0.1^3 = 11.10 kg) falls
# 0.4 m and hits at v = sqrt(2·9.81·0.4) = 2.80 m/s. Linear spring: contact time
# pi·sqrt(m/kn) = 10.5 ms (undamped); with restitution 0.5 the rebound speed is 0.5 × impact speed
# (zeta = -ln e / sqrt(pi^2 + ln^2 e) = 0.2155). The impact point (0.3, 0.3) lies inside a facet,
# away from the shared diagonal x + y = 0.
scenario: normal-impact
duration: 1.0
timestep: {safety: 0.05}
materials:
  rock: {density: 2650}
contacts:
  ball-floor: {kn: 1.0e6, kt_over_kn: 0.3, friction_deg: 30, damping: {restitution: 0.5}}
slope:
  group: floor
  generate: {kind: incline, angle_deg: 0, length: 2.0, width: 2.0, facet_size: 2.0, origin: [0, 0, 0]}
blocks:
  - name: ball
    shape: {kind: sphere, radius: 0.1}
    material: rock
    group: ball
    release: {position: [0.3, 0.3, 0.5], velocity: [0, 0, 0]}
output: {every: 0.001}
