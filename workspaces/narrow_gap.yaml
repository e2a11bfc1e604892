# The inspection point sits behind two towers whose gap is wider than their physical radii
# but narrower than their safety margins: reachable only by entering a margin.
# Expected: possibly_feasible (exit code 3).
name: narrow-gap
origin: {lat: 46.9480, lon: 7.4474, alt: 540.0}
altitude: 25.0
bounds: {x: [0, 12], y: [0, 10]}
grid: {resolution: 0.25, connectivity: 8}
start: {x: 1.0, y: 5.0, theta: 0.0}
obstacles:
  - {name: wall_s, center: [6, -1.5], radius: 5.5, safety_radius: 7.0}
  - {name: wall_n, center: [6, 11.5], radius: 5.5, safety_radius: 7.0}
regions:
  - {name: goal, disc: {center: [10.5, 5], radius: 0.5}}
spec: "G !obs & F goal"
# The relaxed mode's slack weight: with the default k2 = 100 the soft safety barrier is
# nearly hard and the vehicle stops at the margin; k2 = 1 lets it enter the margin as far as
# the gap demands (the physical radius stays a hard barrier).
controller: {k2: 1.0}
