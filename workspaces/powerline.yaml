# A two-span power line on three towers, with vegetation and a base. The drone inspects span 1
# from its start to its end at a 3 m stand-off, then span 2, then returns to base.
# Expected: feasible.
name: powerline-two-spans
origin: {lat: 47.3977, lon: 8.5456, alt: 488.0}
altitude: 30.0
bounds: {x: [0, 40], y: [0, 30]}
grid: {resolution: 0.5, connectivity: 8}
start: {x: 2.0, y: 2.0, theta: 0.0}
obstacles:
  - {name: tower1, center: [5, 18], radius: 0.8, safety_radius: 2.0}
  - {name: tower2, center: [20, 18], radius: 0.8, safety_radius: 2.0}
  - {name: tower3, center: [35, 18], radius: 0.8, safety_radius: 2.0}
  - {name: tree1, center: [12, 9], radius: 2.0, safety_radius: 3.0}
  - {name: tree2, center: [28, 10], radius: 2.5, safety_radius: 3.5}
lines:
  - {name: line_a, points: [[5, 18], [20, 18], [35, 18]], clearance: 1.5}
inspections:
  - {name: span1, line: line_a, from: 0.05, to: 0.45, standoff: 3.0, side: right, width: 1.0}
  - {name: span2, line: line_a, from: 0.55, to: 0.95, standoff: 3.0, side: right, width: 1.0}
regions:
  - {name: base, rect: {min: [0, 0], max: [4, 4]}}
spec: "G !obs & F (span1_start & (span1 U (span1_end & F (span2_start & (span2 U (span2_end & F base))))))"
controller: {t_max: 300}  # room for two laps of specs/patrol_spans.ltl
