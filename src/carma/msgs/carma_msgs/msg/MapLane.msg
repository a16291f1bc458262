# One lane of a MAP intersection: node points in metres east/north of the reference point.
uint8 lane_id
uint8 ingress_approach            # 0 when absent
uint8 egress_approach             # 0 when absent
bool is_vehicle_lane
float64[] x_m
float64[] y_m
uint8[] connecting_lanes
uint8[] signal_groups             # per connecting lane, 0 when unsignalised
