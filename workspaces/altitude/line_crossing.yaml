# A 3-D site (issue 23): a 20 kV line crosses the whole map between two 8 m poles, sagging
# 2 m at mid-span; its side may be changed by climbing over the conductor (`crossing:
# allowed`, 3 m clearance round the catenary; the band starts at 4 m, too high to pass
# under it). A 2 m hedge is flown over, a 12 m shed is
# flown round. In 2-D (no heights) the line is a wall and the goal cannot be reached.
# Expected: feasible.
version: 1
name: line-crossing
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
bounds: {x: [0, 40], y: [0, 30]}
grid: {resolution: 1}
altitude: {min: 4, max: 24, resolution: 2}
start: {x: 5.5, y: 5.5, z: 4}
lines:
  - {name: line, points: [[0, 15], [40, 15]], clearance: 3, heights: [8, 8], sag: 2,
     crossing: allowed}
obstacles:
  - {name: pole_w, center: [0, 15], radius: 0.3, safety_radius: 1.5, height: 8}
  - {name: pole_e, center: [40, 15], radius: 0.3, safety_radius: 1.5, height: 8}
  - {name: hedge, polygon: [[-1, 8], [41, 8], [41, 9], [-1, 9]], safety_buffer: 1, height: 2}
  - {name: shed, polygon: [[18, 20], [24, 20], [24, 23], [18, 23]], safety_buffer: 1,
     height: 12}
regions:
  - {name: goal, rect: {min: [30, 24], max: [38, 29]}}
  - {name: base, rect: {min: [4, 4], max: [7, 7]}}
spec: "G !obs & F (goal & F base)"
