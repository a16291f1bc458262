# One tracked object from sensor fusion, in the map frame (ENU at the map origin).
uint8 CLASS_UNKNOWN=0
uint8 CLASS_VEHICLE=1
uint8 CLASS_PEDESTRIAN=2
uint8 CLASS_CYCLIST=3
uint8 CLASS_STATIC=4
uint8 SOURCE_RADAR=1
uint8 SOURCE_V2X=2
uint32 id                  # static id, independent of sort order
string bsm_id              # BSM temporary id (hex) when heard over V2X, else empty
string static_id           # mobility static id when known, else empty
uint8 sources              # bit set of SOURCE_*
uint8 object_class
float64 x_m
float64 y_m
float64 vx_mps
float64 vy_mps
float64[16] covariance     # state [x y vx vy], row-major
float64 length_m
float64 width_m
float64 heading_deg        # clockwise from north
float64 speed_mps
float64 confidence         # 0..1
float64 last_update_s
