# DJI Mavic 3 Enterprise (M3E) with its own wide and tele camera, one battery.
# Figures from DJI's spec page, https://enterprise.dji.com/mavic-3-enterprise/specs, unless
# marked otherwise; the WPML enums from DJI's WPML reference, Common Elements,
# https://developer.dji.com/doc/cloud-api-tutorial/en/api-reference/dji-wpml/common-element.html
# (checked against its source, github.com/dji-sdk/Cloud-API-Doc v1.11.3: the enums in
# docs/en/60.api-reference/00.dji-wpml/40.common-element.md, globalTransitionalSpeed [0, 15]
# m/s in 30.waylines-wpml.md)
description: DJI Mavic 3 Enterprise, 1 x 77 Wh battery
vehicle:
  v_max: 15.0         # spec page: max horizontal speed 15 m/s (normal mode, forward)
  v_cruise: 5.0       # ltlplan's inspection speed near structures, not a DJI figure
  battery:
    energy_wh: 77.0   # spec page, intelligent flight battery: 77 Wh (5000 mAh, 15.4 V)
    reserve: 0.2      # the field planners' 20 % landing reserve (issue 21), not a DJI figure
  power:
    hover_w: 121.6    # 77 Wh over the 38 min max hovering time (spec page, no wind)
wpml:
  drone_enum: 77      # droneEnumValue: M3E/M3T/M3M
  drone_sub_enum: 0   # droneSubEnumValue: M3E
  payload_enum: 66    # payloadEnumValue: Mavic 3E camera
  payload_position: 0 # main gimbal
  image_format: wide
