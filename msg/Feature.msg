# One component o_t(v_j) of an observation.
string name      # feature name, e.g. "laser_area_mean" (stable across messages; the mapper keys dimensions by it)
string unit      # unit of value, e.g. "m^2", "m^4", "m", "1"
float64 value    # feature value [unit]; 0 and meaningless when missing is true (never NaN)
bool missing     # true: not observed at this time (sensor absent, stale, or too few valid readings)
