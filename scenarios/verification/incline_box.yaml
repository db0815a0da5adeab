# Sliding box: a 0.4 m box (27 overlapping spheres of r = 0.1 m) resting on a 30° incline with
# 20° friction. tan 20° < tan 30° so it slides with a = g (sin 30° - cos 30° tan 20°) = 1.81 m/s^2
# down the dip (+x, -z). The box is turned by 30° about y so its bottom face lies on the plane;
# its centre is 0.2 m (+5 mm clearance) above the plane point 2 m up-dip of the origin.
scenario: incline-box
duration: 2.0
timestep: {safety: 0.2}
materials:
  rock: {density: 2650}
contacts:
  block-slope: {kn: 1.0e8, kt_over_kn: 0.3, friction_deg: 20, damping: {restitution: 0.3}}
slope:
  generate: {kind: incline, angle_deg: 30, length: 8.0, width: 3.0, facet_size: 1.0}
blocks:
  - name: box
    shape: {kind: box, size: [0.4, 0.4, 0.4], sphere_radius: 0.1}
    material: rock
    release:
      position: [-1.6295, 0.0, 1.1775]   # = (-2 cos30°, 0, 2 sin30°) + 0.205·(sin30°, 0, cos30°)
      orientation_deg: [0, 30, 0]
output: {every: 0.01}
