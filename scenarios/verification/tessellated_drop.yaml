# Energy conservation on a tessellated floor: a 4-sphere clump dropped onto a flat generated
# floor of 128 triangles (0.5 m cells), right above the vertex at the origin shared by six
# facets. Nothing dissipates: restitution 1 (no dashpot), no local damping, friction 0 (no
# tangential force), so kinetic + potential energy must stay constant, and the shared
# edges/vertex must not push twice.
scenario: tessellated-drop
duration: 3.0
timestep: {safety: 0.1}
materials:
  rock: {density: 2650}
groups:
  block: {local_damping: 0.0}
  slope: {local_damping: 0.0}
contacts:
  block-slope: {kn: 1.0e7, kt_over_kn: 0.3, friction_deg: 0, damping: {restitution: 1.0}}
slope:
  generate: {kind: incline, angle_deg: 0, length: 4.0, width: 4.0, facet_size: 0.5}
blocks:
  - name: clump
    shape:
      kind: clump
      spheres: [[0, 0, 0, 0.12], [0.15, 0, 0, 0.1], [0, 0.14, 0.03, 0.1], [-0.05, -0.05, 0.12, 0.09]]
    material: rock
    release: {position: [0, 0, 1.0], orientation_deg: [15, 25, 0], angular_velocity: [0, 0, 0]}
output: {every: 0.005}
