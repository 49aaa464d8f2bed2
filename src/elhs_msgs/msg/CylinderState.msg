# Measured state of the hydraulic cylinder, one message per sample.
# SI units throughout. A field whose measurement is missing or invalid holds NaN
# and has its FLAG_*_INVALID bit set in `flags`.

# Bits of `flags`.
uint32 FLAG_POSITION_INVALID=1      # position_m is not a valid measurement
uint32 FLAG_P1_INVALID=2            # p1_pa is not a valid measurement
uint32 FLAG_P2_INVALID=4            # p2_pa is not a valid measurement
uint32 FLAG_SUPPLY_INVALID=8        # supply_pressure_pa is not a valid measurement
uint32 FLAG_END_STOP=16             # piston is at (or past) a mechanical end stop
uint32 FLAG_SENSOR_FAULT=32         # a sensor or the acquisition reported a fault
uint32 FLAG_SAFE_COMMAND_ACTIVE=64  # plant/valve is holding the safe command
uint32 FLAG_COMMAND_INVALID=128     # last command received was NaN/Inf/out of range
uint32 FLAG_COMMAND_TIMEOUT=256     # no valid command arrived within the timeout
uint32 FLAG_COMMAND_REFUSED=512     # since the last sample a command was refused (future or old
                                    # sample, or a foreign publisher on `command`)
uint32 FLAG_SAFE_HOLD=1024          # with FLAG_SAFE_COMMAND_ACTIVE: a category 2 stop, the valve
                                    # side holds the rod on its trusted position (the hold's
                                    # voltage in valve_command_v); without: the valve at null

std_msgs/Header header      # stamp: time of sampling; frame_id: sensor frame
uint64 seq                  # sample sequence number (-), increases by one per sample
float64 position_m          # piston position (m)
float64 p1_pa               # pressure in chamber 1 (Pa)
float64 p2_pa               # pressure in chamber 2 (Pa)
float64 supply_pressure_pa  # supply pressure (Pa); NaN when not measured
float64 valve_command_v     # command the valve side applied over the period that ended at this
                            # sample (V): the safe stop's when FLAG_SAFE_COMMAND_ACTIVE
uint32 flags                # bitwise OR of the FLAG_* constants above
