# One component o_t(v_j) of an observation.
string name      # feature name, e.g. "laser_area_mean" (stable across messages; the mapper keys dimensions by it)
string unit      # unit of value, lower and upper, e.g. "m^2", "m^4", "m", "1"
float64 value    # feature value [unit]; 0 and meaningless when missing is true (never NaN)
bool missing     # true: not observed at this time (sensor absent, stale, or too few valid readings)
float64 lower    # smallest value the sensor can physically produce [unit] (the mapper draws initial means inside [lower, upper])
float64 upper    # largest value the sensor can physically produce [unit]
