# DJI Matrice 300 RTK with a Zenmuse H20T, flown on two TB60 batteries.
# Figures from DJI's spec page, https://enterprise.dji.com/matrice-300/specs, unless marked
# otherwise; the WPML enums from DJI's WPML reference, Common Elements,
# https://developer.dji.com/doc/cloud-api-tutorial/en/api-reference/dji-wpml/common-element.html
# (checked against its source, github.com/dji-sdk/Cloud-API-Doc v1.11.3: the enums in
# docs/en/60.api-reference/00.dji-wpml/40.common-element.md, globalTransitionalSpeed [0, 15]
# m/s in 30.waylines-wpml.md)
description: DJI Matrice 300 RTK, 2 x TB60, Zenmuse H20T
vehicle:
  # spec page: max horizontal speed 23 m/s (S mode), 17 m/s (P mode); a WPML mission's
  # transitional speed is at most 15 m/s (WPML reference, waylines.wpml), the limit kept here
  v_max: 15.0
  v_cruise: 5.0       # ltlplan's inspection speed near structures, not a DJI figure
  battery:
    energy_wh: 548.0  # spec page, TB60: 274 Wh (5935 mAh, 52.8 V); the M300 flies two
    reserve: 0.2      # the field planners' 20 % landing reserve (issue 21), not a DJI figure
  power:
    hover_w: 598.0    # 548 Wh over the 55 min max flight time (spec page: no payload, no wind)
wpml:
  drone_enum: 60      # droneEnumValue: M300 RTK
  drone_sub_enum: 0
  payload_enum: 43    # payloadEnumValue: H20T
  payload_position: 0 # front left gimbal
  image_format: wide
