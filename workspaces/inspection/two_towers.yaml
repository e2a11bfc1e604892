# Two towers photographed from view regions, a pack too small to do both in one sortie, and
# a landing site between them (issue 21).
version: 1
name: two towers, one landing site
bounds: {x: [0, 120], y: [0, 30]}
grid: {resolution: 2}
start: {x: 3, y: 15}
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
altitude: 30
obstacles:
  - {name: tower_1, center: [60, 15], radius: 1.0, safety_radius: 6.0}
  - {name: tower_2, center: [110, 15], radius: 1.0, safety_radius: 6.0}
regions:
  - {name: base, rect: {min: [0, 10], max: [8, 20]}}
  - {name: pad, rect: {min: [40, 0], max: [48, 8]}}
  - {name: view_1, rect: {min: [50, 22], max: [58, 30]}}
  - {name: view_2, rect: {min: [100, 22], max: [108, 30]}}
actions:
  - {name: photo_1, at: view_1, hover: 20, photos: 4, gimbal_pitch: -20, heading: {toward: tower_1}}
  - {name: photo_2, at: view_2, hover: 20, photos: 4, gimbal_pitch: -20, heading: 135}
stations:
  - {region: base, swap_time: 90}
  - {region: pad, swap_time: 120}
vehicle:
  v_max: 5
  v_cruise: 4
  battery: {energy_wh: 3.2, reserve: 0.2}
  power: {hover_w: 150}
spec: "G !obs & F photo_1 & F photo_2 & F base"
