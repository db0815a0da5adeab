# Rolling sphere: r = 0.2 m on a 20° incline with 30° friction. tan 20° <= 3.5 tan 30°, so the
# sphere rolls without slip with a = (5/7) g sin 20° = 2.397 m/s^2 along the dip. It starts
# touching the plane (centre 0.2 m along the normal above the plane point 3 m up-dip).
scenario: rolling-sphere
duration: 2.0
timestep: {safety: 0.2}
materials:
  rock: {density: 2650}
contacts:
  block-slope: {kn: 1.0e7, kt_over_kn: 0.3, friction_deg: 30, damping: {ratio: 0.3}}
slope:
  generate: {kind: incline, angle_deg: 20, length: 12.0, width: 3.0, facet_size: 1.5}
blocks:
  - name: ball
    shape: {kind: sphere, radius: 0.2}
    material: rock
    release:
      position: [-2.75063, 0.0, 1.21399]  # = (-3 cos20°, 0, 3 sin20°) + 0.2·(sin20°, 0, cos20°)
output: {every: 0.01}
