# A multi-tower inspection site: a row of towers along a line, vegetation, a base.
# The drone inspects two points along the line in order, then returns to base.
# Expected: feasible.
name: towers
origin: {lat: 46.9480, lon: 7.4474, alt: 540.0}
altitude: 25.0
bounds: {x: [0, 30], y: [0, 20]}
grid: {resolution: 0.5, connectivity: 8}
start: {x: 2.0, y: 2.0, theta: 0.0}
obstacles:
  - {name: tower1, center: [5, 10], radius: 0.6, safety_radius: 1.5}
  - {name: tower2, center: [15, 10], radius: 0.6, safety_radius: 1.5}
  - {name: tower3, center: [25, 10], radius: 0.6, safety_radius: 1.5}
  - {name: tree1, center: [10, 5], radius: 1.5, safety_radius: 2.5}
  - {name: tree2, center: [20, 14], radius: 1.5, safety_radius: 2.5}
regions:
  - {name: base, rect: {min: [0, 0], max: [4, 4]}}
  - {name: span1, disc: {center: [10, 12.5], radius: 1.0}}
  - {name: span2, disc: {center: [20, 7.5], radius: 1.0}}
spec: "G !obs & F (span1 & F (span2 & F base))"
# The patrol spec (specs/towers_patrol.ltl) flies long laps: allow time for them.
controller: {t_max: 240}
