# Status of the CAN bridge to the bench (elhs_daq_bridge/daq_bridge), published on
# `bridge_status` at bridge.status_rate_hz and on every transition. The recorder
# records it, so the bag tells afterwards why the valve went safe.

# Values of `state`.
uint8 STATE_DISARMED=0   # the valve frame carries the safe command (0 V, Enable 0)
uint8 STATE_ARMED=1      # commands reach the valve (after the valve side's rules and limits)
uint8 STATE_FAULT=2      # a fault is latched: safe command until ~/arm clears it

std_msgs/Header header
uint8 state
uint8 lifecycle_state          # the node's lifecycle state, lifecycle_msgs/State ids:
                               # 1 unconfigured, 2 inactive, 3 active, 4 finalized
bool estop                     # the `estop` topic latched an emergency stop
string[] faults                # every fault latched since the last arm, with its cause
string last_transition         # the last arm / disarm / fault / reconnect, with its cause
float64 command_v              # setpoint of the last valve frame sent (V)
uint64 samples                 # samples published on `state`
uint64 frames_received         # CAN frames received
uint64 frames_used             # frames that passed length, CRC and alive-counter checks
uint64 frames_sent             # frames sent (valve setpoint, DAQ configuration)
uint64 rejected_unknown_id
uint64 rejected_bad_length
uint64 rejected_bad_crc
uint64 rejected_repeated_counter
uint64 rejected_counter_jump
uint64 rejected_undecodable
uint64 rejected_old_sample      # SampleSeq behind the last sample: a replay, a late frame
uint64 rejected_seq_jump        # SampleSeq beyond bridge.sensor_seq_window ahead
uint32 seq_resyncs              # new SampleSeq sequences adopted (a DAQ restart)
uint64 implausible_samples      # samples published with a channel the limits.* rules refused
uint64 implausible_range        # channels outside their range (a pressure above supply + margin)
uint64 implausible_rate         # channels faster than the rod's speed, acceleration, pressure rate
uint64 incomplete_samples      # samples published with a channel missing (NaN, flagged)
string bus_state               # active | error_passive | bus_off | disconnected | closed (cleaned up)
uint32 bus_error_frames        # error frames seen
uint32 reconnects              # times the interface was reopened after a fault
float64 position_v             # raw volts of the last sample, as the DAQ sent them (V):
float64 p1_v                   #   position, P1, P2 and supply; NaN where its frame is missing
float64 p2_v
float64 supply_v
bool daq_output_enabled        # DAQ_STATUS: the DAQ's valve output is enabled
bool daq_watchdog_tripped      # DAQ_STATUS: the DAQ's output watchdog tripped
float64 daq_watchdog_test_ms   # the last ~/test_daq_watchdog: its last setpoint -> the DAQ
                               # reporting its output off (ms); NaN: none, or not cut
string daq_watchdog_test       # that test's outcome in words ("" before the first)
