# Scale benchmark instance, N = 20: written by bench/make_instances.py (seed 20240611); do not edit.
# 52 disc obstacles in 4 walls, goals a, b, c.
name: grid-20
bounds: {x: [0, 20], y: [0, 20]}
grid: {resolution: 1, connectivity: 8}
start: {x: 1.5, y: 1.5, theta: 0}
obstacles:
  - {name: wall1_0, center: [0, 5], radius: 0.6, safety_radius: 1}
  - {name: wall1_1, center: [1, 5], radius: 0.6, safety_radius: 1}
  - {name: wall1_2, center: [2, 5], radius: 0.6, safety_radius: 1}
  - {name: wall1_3, center: [3, 5], radius: 0.6, safety_radius: 1}
  - {name: wall1_4, center: [4, 5], radius: 0.6, safety_radius: 1}
  - {name: wall1_5, center: [5, 5], radius: 0.6, safety_radius: 1}
  - {name: wall1_6, center: [6, 5], radius: 0.6, safety_radius: 1}
  - {name: wall1_7, center: [7, 5], radius: 0.6, safety_radius: 1}
  - {name: wall1_8, center: [8, 5], radius: 0.6, safety_radius: 1}
  - {name: wall1_9, center: [9, 5], radius: 0.6, safety_radius: 1}
  - {name: wall1_10, center: [10, 5], radius: 0.6, safety_radius: 1}
  - {name: wall1_11, center: [11, 5], radius: 0.6, safety_radius: 1}
  - {name: wall1_12, center: [12, 5], radius: 0.6, safety_radius: 1}
  - {name: wall1_13, center: [13, 5], radius: 0.6, safety_radius: 1}
  - {name: wall1_14, center: [14, 5], radius: 0.6, safety_radius: 1}
  - {name: wall1_15, center: [15, 5], radius: 0.6, safety_radius: 1}
  - {name: wall1_16, center: [16, 5], radius: 0.6, safety_radius: 1}
  - {name: wall2_0, center: [4, 10], radius: 0.6, safety_radius: 1}
  - {name: wall2_1, center: [5, 10], radius: 0.6, safety_radius: 1}
  - {name: wall2_2, center: [6, 10], radius: 0.6, safety_radius: 1}
  - {name: wall2_3, center: [7, 10], radius: 0.6, safety_radius: 1}
  - {name: wall2_4, center: [8, 10], radius: 0.6, safety_radius: 1}
  - {name: wall2_5, center: [9, 10], radius: 0.6, safety_radius: 1}
  - {name: wall2_6, center: [10, 10], radius: 0.6, safety_radius: 1}
  - {name: wall2_7, center: [11, 10], radius: 0.6, safety_radius: 1}
  - {name: wall2_8, center: [12, 10], radius: 0.6, safety_radius: 1}
  - {name: wall2_9, center: [13, 10], radius: 0.6, safety_radius: 1}
  - {name: wall2_10, center: [14, 10], radius: 0.6, safety_radius: 1}
  - {name: wall2_11, center: [15, 10], radius: 0.6, safety_radius: 1}
  - {name: wall2_12, center: [16, 10], radius: 0.6, safety_radius: 1}
  - {name: wall2_13, center: [17, 10], radius: 0.6, safety_radius: 1}
  - {name: wall2_14, center: [18, 10], radius: 0.6, safety_radius: 1}
  - {name: wall2_15, center: [19, 10], radius: 0.6, safety_radius: 1}
  - {name: wall2_16, center: [20, 10], radius: 0.6, safety_radius: 1}
  - {name: wall3_0, center: [0, 15], radius: 0.6, safety_radius: 1}
  - {name: wall3_1, center: [1, 15], radius: 0.6, safety_radius: 1}
  - {name: wall3_2, center: [2, 15], radius: 0.6, safety_radius: 1}
  - {name: wall3_3, center: [3, 15], radius: 0.6, safety_radius: 1}
  - {name: wall3_4, center: [4, 15], radius: 0.6, safety_radius: 1}
  - {name: wall3_5, center: [5, 15], radius: 0.6, safety_radius: 1}
  - {name: wall3_6, center: [6, 15], radius: 0.6, safety_radius: 1}
  - {name: wall3_7, center: [7, 15], radius: 0.6, safety_radius: 1}
  - {name: wall3_8, center: [8, 15], radius: 0.6, safety_radius: 1}
  - {name: wall3_9, center: [9, 15], radius: 0.6, safety_radius: 1}
  - {name: wall3_10, center: [10, 15], radius: 0.6, safety_radius: 1}
  - {name: wall3_11, center: [11, 15], radius: 0.6, safety_radius: 1}
  - {name: wall3_12, center: [12, 15], radius: 0.6, safety_radius: 1}
  - {name: wall3_13, center: [13, 15], radius: 0.6, safety_radius: 1}
  - {name: wall3_14, center: [14, 15], radius: 0.6, safety_radius: 1}
  - {name: wall3_15, center: [15, 15], radius: 0.6, safety_radius: 1}
  - {name: wall3_16, center: [16, 15], radius: 0.6, safety_radius: 1}
  - {name: wall4_0, center: [12, 6], radius: 0.6, safety_radius: 1}
regions:
  - {name: a, disc: {center: [13.5, 17.5], radius: 1.5}}
  - {name: b, disc: {center: [18.5, 4.5], radius: 1.5}}
  - {name: c, disc: {center: [13.5, 12.5], radius: 1.5}}
