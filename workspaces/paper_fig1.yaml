# The paper's scene (Figure 1): one tower at (2, 5), the inspection target at (8, 8),
# the drone starting on the left. Expected: feasible.
name: paper-fig1
bounds: {x: [0, 10], y: [0, 10]}
grid: {resolution: 0.25, connectivity: 8}
start: {x: 0.5, y: 4.0, theta: 0.0}
obstacles:
  - {name: tower, center: [2, 5], radius: 0.5, safety_radius: 1.0}
regions:
  - {name: goal, disc: {center: [8, 8], radius: 0.5}}
spec: "G !obs & F goal"
