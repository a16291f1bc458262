# One radar detection/track in the sensor frame (x forward, y left, at the radar mount).
uint32 id                        # device track id; the device may reuse it for another object
float64 range_m                  # to the object's point nearest the sensor (a lead vehicle's rear face)
float64 azimuth_rad              # of that point, from the sensor +x axis, positive left (CCW)
float64 range_rate_mps           # rate of change of range (negative = closing)
float64 range_variance           # m^2 (fusion raises values below a small floor)
float64 azimuth_variance         # rad^2
float64 range_rate_variance      # (m/s)^2
float64 length_m                 # 0 when unknown
float64 width_m                  # 0 when unknown
uint8 object_class               # ExternalObject.CLASS_*
