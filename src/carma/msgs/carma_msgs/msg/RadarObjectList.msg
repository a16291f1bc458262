# Radar driver output: /<vehicle>/drivers/radar/objects.
# max_range_m and fov_rad describe what the radar could see in this frame, so fusion
# does not count an object outside the field of view as missed.
std_msgs/Header header
RadarObject[] objects
float64 max_range_m
float64 fov_rad                  # full field of view, centred on the sensor +x axis
float64 near_range_m             # wide near-range mode up to this range (0: none)
float64 near_fov_rad             # its full field of view (0: none)
