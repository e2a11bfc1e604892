# The target is ringed by towers whose safety radii overlap even at their physical radii:
# no path reaches it. Expected: infeasible (exit code 1), the ring named as the cause.
name: enclosed
bounds: {x: [0, 12], y: [0, 12]}
grid: {resolution: 0.25, connectivity: 8}
start: {x: 1.0, y: 1.0, theta: 0.0}
obstacles:
  - {name: ring_e, center: [10, 8], radius: 1.2, safety_radius: 1.5}
  - {name: ring_ne, center: [9.4, 9.4], radius: 1.2, safety_radius: 1.5}
  - {name: ring_n, center: [8, 10], radius: 1.2, safety_radius: 1.5}
  - {name: ring_nw, center: [6.6, 9.4], radius: 1.2, safety_radius: 1.5}
  - {name: ring_w, center: [6, 8], radius: 1.2, safety_radius: 1.5}
  - {name: ring_sw, center: [6.6, 6.6], radius: 1.2, safety_radius: 1.5}
  - {name: ring_s, center: [8, 6], radius: 1.2, safety_radius: 1.5}
  - {name: ring_se, center: [9.4, 6.6], radius: 1.2, safety_radius: 1.5}
regions:
  - {name: goal, disc: {center: [8, 8], radius: 0.5}}
spec: "G !obs & F goal"
