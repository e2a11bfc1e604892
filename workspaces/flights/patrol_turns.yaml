# The crew trial's U-turn patrol (issue 20, item 11): three spans of one line on four towers,
# each inspected both ways from a 2 m wide corridor 8 m from the line, over and over (G F
# each span start to end and end to start, without leaving its corridor on the way). The
# suffix turns back 180 deg inside every corridor's end caps, where the formula keeps the
# vehicle in the corridor; at this resolution the plan's turns lie 1 cm inside the caps.
# Expected: feasible, and flown: bench/bench_patrol_turns.py.
name: patrol-turns
origin: {lat: 47.3977, lon: 8.5456, alt: 488.0}
altitude: 30.0
bounds: {x: [0, 50], y: [0, 24]}
grid: {resolution: 0.6666666666666666, connectivity: 8}
start: {x: 2.0, y: 2.0, theta: 0.0}
obstacles:
  - {name: tower1, center: [4, 14], radius: 0.8, safety_radius: 1.8}
  - {name: tower2, center: [18, 14], radius: 0.8, safety_radius: 1.8}
  - {name: tower3, center: [32, 14], radius: 0.8, safety_radius: 1.8}
  - {name: tower4, center: [46, 14], radius: 0.8, safety_radius: 1.8}
lines:
  - {name: line_a, points: [[4, 14], [18, 14], [32, 14], [46, 14]], clearance: 1.5}
inspections:
  - {name: s1, line: line_a, from: 0.04, to: 0.30, standoff: 8.0, side: right, width: 2.0}
  - {name: s2, line: line_a, from: 0.37, to: 0.63, standoff: 8.0, side: right, width: 2.0}
  - {name: s3, line: line_a, from: 0.70, to: 0.96, standoff: 8.0, side: right, width: 2.0}
spec: >-
  G !obs
  & G F (s1_start & (s1 U s1_end)) & G F (s1_end & (s1 U s1_start))
  & G F (s2_start & (s2 U s2_end)) & G F (s2_end & (s2 U s2_start))
  & G F (s3_start & (s3 U s3_end)) & G F (s3_end & (s3 U s3_start))
