# A line leaving a substation: the substation's fence is a polygon the drone must never
# enter, the line's first span is inspected from the north side, then the drone lands at base.
# Expected: feasible.
name: substation
origin: {lat: 47.3769, lon: 8.5417, alt: 408.0}
altitude: 20.0
bounds: {x: [0, 40], y: [0, 30]}
grid: {resolution: 0.5, connectivity: 8}
start: {x: 36.0, y: 3.0, theta: 3.14159}
obstacles:
  - {name: tower1, center: [14, 12], radius: 0.8, safety_radius: 2.0}
  - {name: tower2, center: [34, 12], radius: 0.8, safety_radius: 2.0}
  - {name: hedge, center: [24, 22], radius: 2.0, safety_radius: 3.0}
lines:
  - {name: feeder, points: [[6, 12], [14, 12], [34, 12]], clearance: 1.5}
inspections:
  - {name: span1, line: feeder, from: 0.35, to: 0.9, standoff: 3.0, side: left, width: 1.0}
regions:
  - {name: substation, polygon: [[1, 6], [8, 4], [10, 12], [7, 19], [1, 17]]}
  - {name: base, rect: {min: [34, 0], max: [38, 4]}}
spec: "G (!obs & !substation) & F (span1_start & (span1 U (span1_end & F base)))"
controller: {t_max: 150}
