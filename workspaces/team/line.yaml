# Imported by `ltlplan import` from line_1500m.osm
# clearances: OSHA 29 CFR 1910.269 Table R-6, phase to ground (ltlplan/gis/clearances.yaml)
# drone stand-off: EN 50110-1:2013 Annex A Table A.1, vicinity zone D_V; views <tower>_view_left|right
# then made a team site (issue 24): three drones, two south of the line and one north (in
# 2-D the conductor is a wall: a side is reached round a line end), nine span sides to
# inspect end to end (west to east), each by exactly one drone, 10 m apart at all times
version: 1
name: team_line
origin: {lat: 47.4000529, lon: 8.5099647, alt: 0.0}
altitude: 30.0
bounds: {x: [-780.0, 780.0], y: [-68.0, 68.0]}
grid: {resolution: 1.0, connectivity: 8, mask: {buffer: 16.0}}
lines:
  - {name: nordlinie, points: [[-752.2005, -5.8332], [-451.3187, -5.2748], [-150.4365, 17.2346], [150.4445, -0.554], [451.3242, 21.8862], [752.2057, 12.5113]], clearance: 0.95}  # osm way 77, line_1500m.osm, named "Nordlinie"
inspections:
  - {name: nordlinie_s1_left, line: nordlinie, from: 0.0, to: 0.199689001, standoff: 8.0, side: left, width: 3.0}  # span tower_1-tower_2: osm node 1001, line_1500m.osm to osm node 1002
  - {name: nordlinie_s1_right, line: nordlinie, from: 0.0, to: 0.199689001, standoff: 8.0, side: right, width: 3.0}  # span tower_1-tower_2: osm node 1001, line_1500m.osm to osm node 1002
  - {name: nordlinie_s2_left, line: nordlinie, from: 0.199689001, to: 0.399935948, standoff: 8.0, side: left, width: 3.0}  # span tower_2-tower_3: osm node 1002, line_1500m.osm to osm node 1003
  - {name: nordlinie_s2_right, line: nordlinie, from: 0.199689001, to: 0.399935948, standoff: 8.0, side: right, width: 3.0}  # span tower_2-tower_3: osm node 1002, line_1500m.osm to osm node 1003
  - {name: nordlinie_s3_left, line: nordlinie, from: 0.399935948, to: 0.599972763, standoff: 8.0, side: left, width: 3.0}  # span tower_3-tower_4: osm node 1003, line_1500m.osm to osm node 1004
  - {name: nordlinie_s3_right, line: nordlinie, from: 0.399935948, to: 0.599972763, standoff: 8.0, side: right, width: 3.0}  # span tower_3-tower_4: osm node 1003, line_1500m.osm to osm node 1004
  - {name: nordlinie_s4_left, line: nordlinie, from: 0.599972763, to: 0.800214634, standoff: 8.0, side: left, width: 3.0}  # span tower_4-tower_5: osm node 1004, line_1500m.osm to osm node 1005
  - {name: nordlinie_s4_right, line: nordlinie, from: 0.599972763, to: 0.800214634, standoff: 8.0, side: right, width: 3.0}  # span tower_4-tower_5: osm node 1004, line_1500m.osm to osm node 1005
  - {name: nordlinie_s5_left, line: nordlinie, from: 0.800214634, to: 1.0, standoff: 8.0, side: left, width: 3.0}  # span tower_5-tower_6: osm node 1005, line_1500m.osm to osm node 1006
  - {name: nordlinie_s5_right, line: nordlinie, from: 0.800214634, to: 1.0, standoff: 8.0, side: right, width: 3.0}  # span tower_5-tower_6: osm node 1005, line_1500m.osm to osm node 1006
obstacles:
  - {name: tower_1, center: [-752.2005, -5.8332], radius: 3.0, safety_radius: 3.95}  # osm node 1001, line_1500m.osm, named "1"
  - {name: tower_2, center: [-451.3187, -5.2748], radius: 3.0, safety_radius: 3.95}  # osm node 1002, line_1500m.osm, named "2"
  - {name: tower_3, center: [-150.4365, 17.2346], radius: 3.0, safety_radius: 3.95}  # osm node 1003, line_1500m.osm, named "3"
  - {name: tower_4, center: [150.4445, -0.554], radius: 3.0, safety_radius: 3.95}  # osm node 1004, line_1500m.osm, named "4"
  - {name: tower_5, center: [451.3242, 21.8862], radius: 3.0, safety_radius: 3.95}  # osm node 1005, line_1500m.osm, named "5"
  - {name: tower_6, center: [752.2057, 12.5113], radius: 3.0, safety_radius: 3.95}  # osm node 1006, line_1500m.osm, named "6"
  - {name: tree_1025, center: [49.6246, 24.6819], radius: 3.0, safety_radius: 4.0}  # osm node 1025, line_1500m.osm
  - {name: tree_1026, center: [565.575, -3.7973], radius: 3.0, safety_radius: 4.0}  # osm node 1026, line_1500m.osm
  - {name: tree_1027, center: [-462.3115, -29.4997], radius: 3.0, safety_radius: 4.0}  # osm node 1027, line_1500m.osm
  - {name: wood_300, polygon: [[-526.1213, -38.4443], [-519.2888, -28.1831], [-485.1236, -29.031], [-459.9645, -38.4498], [-483.7664, -48.6319], [-521.4421, -49.9405]], safety_buffer: 2.0}  # osm way 300, line_1500m.osm
  - {name: wood_301, polygon: [[-26.8881, 40.2912], [-16.8031, 49.9637], [15.233, 49.052], [40.6794, 40.2913], [14.1838, 32.1306], [-16.2748, 30.9188]], safety_buffer: 2.0}  # osm way 301, line_1500m.osm
  - {name: wood_302, polygon: [[456.7467, -10.8222], [484.3286, -0.9584], [516.4633, -2.1898], [541.352, -10.815], [521.1453, -22.1348], [479.3106, -23.5837]], safety_buffer: 2.0}  # osm way 302, line_1500m.osm
regions:
  - {name: base, disc: {center: [-755.6102, -14.1083], radius: 2.0}}  # beside tower_1
  - {name: tower_1_view_left, disc: {center: [-752.2153, 2.1668], radius: 1.5}}  # view of tower_1, left of nordlinie
  - {name: tower_1_view_right, disc: {center: [-752.1857, -13.8332], radius: 1.5}}  # view of tower_1, right of nordlinie
  - {name: tower_2_view_left, disc: {center: [-451.6253, 2.7246], radius: 1.5}}  # view of tower_2, left of nordlinie
  - {name: tower_2_view_right, disc: {center: [-451.0123, -13.2689], radius: 1.5}}  # view of tower_2, right of nordlinie
  - {name: tower_3_view_left, disc: {center: [-150.4993, 25.2344], radius: 1.5}}  # view of tower_3, left of nordlinie
  - {name: tower_3_view_right, disc: {center: [-150.3736, 9.2169], radius: 1.5}}  # view of tower_3, right of nordlinie
  - {name: tower_4_view_left, disc: {center: [150.3825, 7.4636], radius: 1.5}}  # view of tower_4, left of nordlinie
  - {name: tower_4_view_right, disc: {center: [150.5063, -8.5538], radius: 1.5}}  # view of tower_4, right of nordlinie
  - {name: tower_5_view_left, disc: {center: [451.1505, 29.8843], radius: 1.5}}  # view of tower_5, left of nordlinie
  - {name: tower_5_view_right, disc: {center: [451.4981, 13.8769], radius: 1.5}}  # view of tower_5, right of nordlinie
  - {name: tower_6_view_left, disc: {center: [752.4548, 20.5074], radius: 1.5}}  # view of tower_6, left of nordlinie
  - {name: tower_6_view_right, disc: {center: [751.9566, 4.5152], radius: 1.5}}  # view of tower_6, right of nordlinie
vehicle: {v_max: 8.0}
vehicles:
  - {name: north, start: {x: -760.0, y: 22.0}}  # north-west of tower_1
  - {name: west, start: {x: -755.6102, y: -14.1083}}  # at the base, beside tower_1
  - {name: centre, start: {x: -150.0, y: -22.0}}  # south of tower_3
team: {separation: 10.0}
spec:
  hard: "G !obs"
  tasks:
    - {name: s1_left, formula: "F (nordlinie_s1_left_start & (nordlinie_s1_left U nordlinie_s1_left_end))"}
    - {name: s2_left, formula: "F (nordlinie_s2_left_start & (nordlinie_s2_left U nordlinie_s2_left_end))"}
    - {name: s3_left, formula: "F (nordlinie_s3_left_start & (nordlinie_s3_left U nordlinie_s3_left_end))"}
    - {name: s4_left, formula: "F (nordlinie_s4_left_start & (nordlinie_s4_left U nordlinie_s4_left_end))"}
    - {name: s1_right, formula: "F (nordlinie_s1_right_start & (nordlinie_s1_right U nordlinie_s1_right_end))"}
    - {name: s2_right, formula: "F (nordlinie_s2_right_start & (nordlinie_s2_right U nordlinie_s2_right_end))"}
    - {name: s3_right, formula: "F (nordlinie_s3_right_start & (nordlinie_s3_right U nordlinie_s3_right_end))"}
    - {name: s4_right, formula: "F (nordlinie_s4_right_start & (nordlinie_s4_right U nordlinie_s4_right_end))"}
    - {name: s5_right, formula: "F (nordlinie_s5_right_start & (nordlinie_s5_right U nordlinie_s5_right_end))"}
