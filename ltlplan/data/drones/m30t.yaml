# DJI Matrice 30T with its own camera (wide, zoom, thermal), flown on two TB30 batteries.
# Figures from DJI's spec page, https://enterprise.dji.com/matrice-30/specs, unless marked
# otherwise; the WPML enums from DJI's WPML reference, Common Elements,
# https://developer.dji.com/doc/cloud-api-tutorial/en/api-reference/dji-wpml/common-element.html
# (checked against its source, github.com/dji-sdk/Cloud-API-Doc v1.11.3: the enums in
# docs/en/60.api-reference/00.dji-wpml/40.common-element.md, globalTransitionalSpeed [0, 15]
# m/s in 30.waylines-wpml.md)
# (23 m/s and the 41 min max flight time also at https://dronespec.dronedesk.io/part2toword?id=27,
# an operating safety case generated from DJI's M30 series data)
description: DJI Matrice 30T, 2 x TB30
vehicle:
  # spec page: max horizontal speed 23 m/s; a WPML mission's transitional speed is at most
  # 15 m/s (WPML reference, waylines.wpml), the limit kept here
  v_max: 15.0
  v_cruise: 5.0       # ltlplan's inspection speed near structures, not a DJI figure
  battery:
    energy_wh: 263.2  # spec page, TB30: 131.6 Wh; the M30 flies two
    reserve: 0.2      # the field planners' 20 % landing reserve (issue 21), not a DJI figure
  power:
    hover_w: 438.7    # 263.2 Wh over the 36 min max hovering time (spec page, no wind)
wpml:
  drone_enum: 67      # droneEnumValue: M30/M30T
  drone_sub_enum: 1   # droneSubEnumValue: M30T
  payload_enum: 53    # payloadEnumValue: M30T camera
  payload_position: 0 # main gimbal
  image_format: wide
