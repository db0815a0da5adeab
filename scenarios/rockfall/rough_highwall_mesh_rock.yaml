# A generated highwall of two faces (75° above the bench, 60° below) with seeded roughness and a
# muck pile region (box) at the toe; five Monte Carlo releases of a rock read from a closed mesh
# (data/rock.obj) filled with 30 spheres, sizes scaled 0.8-1.2. The run ends when every rock has
# passed the barrier gauge, come to rest or left the slope.
scenario: rough-highwall-mesh-rock
duration: 8.0
seed: 2
timestep: {safety: 0.2}
materials:
  rock: {density: 2650}
contacts:
  block-slope: {kn: 5.0e7, friction_deg: 32, damping: {restitution: 0.4}}
  block-muck:  {kn: 1.0e7, friction_deg: 40, damping: {restitution: 0.1}}
slope:
  generate:
    kind: highwall
    height: 20.0
    face_angle_deg: 75
    width: 16.0
    crest_length: 4.0
    toe_length: 14.0
    benches: [{at: 10.0, width: 2.5, face_angle_deg: 60}]
    facet_size: 1.0
  roughness: {amplitude: 0.08, correlation_length: 3.0, seed: 5}
  regions:
    - {group: muck, box: [[14.0, -8.0, -1.0], [19.0, 8.0, 1.0]]}
blocks:
  - name: rock
    shape: {kind: mesh, file: data/rock.obj, spheres: 30}
    material: rock
    monte_carlo:
      count: 5
      area: [[0.6, -5.0, 21.0], [1.0, 5.0, 21.0]]
      velocity: {min: [0.5, 0, 0], max: [1.5, 0, 0]}
      angular_velocity: {min: [0, -1, 0], max: [0, 1, 0]}
      size_scale: {min: 0.8, max: 1.2}
gauges:
  - {name: barrier, polyline: [[22, -8], [22, 8]]}
stop: {when: [past_gauge, at_rest, left_domain], gauge: barrier}
output: {every: 0.01}
