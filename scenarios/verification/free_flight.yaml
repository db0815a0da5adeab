# Free flight: a sphere thrown with no slope. Check x(t) = x0 + v0 t + g t^2 / 2 exactly
# (x0 = [0, 0, 10] m, v0 = [5, 0, 5] m/s, g = -9.81 m/s^2 along z) and constant spin.
scenario: free-flight
duration: 2.0                    # s (apex at t = 0.51 s, z = 11.27 m)
timestep: {dt: 1.0e-4}           # no contact: the automatic step has nothing to scale with
materials:
  rock: {density: 2650}
blocks:
  - name: ball
    shape: {kind: sphere, radius: 0.1}
    material: rock
    release: {position: [0, 0, 10], velocity: [5, 0, 5], angular_velocity: [0, 3, 0]}
output: {every: 0.01}
