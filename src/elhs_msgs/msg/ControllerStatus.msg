# Internal signals of the controller for one control step, for logging and
# diagnosis. GISMC-PPC quantities follow eq. 21-29; a controller that has no
# such quantity (a baseline) leaves it NaN.

# Bits of `flags`.
uint32 FLAG_FAULT=1            # the controller is in a fault state
uint32 FLAG_SATURATED=2        # command_v differs from command_unsaturated_v
uint32 FLAG_PPF_BOUNDARY=4     # error_m reached a prescribed performance bound
uint32 FLAG_STALE_STATE=8      # the CylinderState used was older than allowed
uint32 FLAG_INVALID_STATE=16   # the CylinderState used had invalid fields
uint32 FLAG_SAFE_COMMAND=32    # command_v is the safe command
uint32 FLAG_PPF_RESTART=64     # gismc_ppc restarted its funnel from the current error
uint32 FLAG_MODEL_MISMATCH=128 # gismc_ppc's observer innovation says its model is off

std_msgs/Header header                # stamp: time the step was computed
uint64 state_seq                      # seq of the CylinderState used (-)
string controller                     # controller name
string trajectory                     # reference trajectory name
float64 reference_m                   # reference position (m)
float64 reference_velocity_m_s        # reference velocity (m/s)
float64 reference_acceleration_m_s2   # reference acceleration (m/s^2)
float64 reference_jerk_m_s3           # reference jerk (m/s^3)
float64 error_m                       # tracking error, position minus reference (m)
float64 ppf_upper_m                   # upper prescribed performance bound on error_m (m)
float64 ppf_lower_m                   # lower prescribed performance bound on error_m (m)
float64 z1                            # transformed error of eq. 25 (dimensionless)
float64 sliding_variable              # sliding variable s of eq. 26 (unit as defined there)
float64 command_unsaturated_v         # command before saturation (V)
float64 command_v                     # command sent to the valve (V)
float64 compute_time_s                # wall time spent computing this step (s)
uint32 flags                          # bitwise OR of the FLAG_* constants above
