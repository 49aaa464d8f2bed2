# The example rig: a template for config/rigs/<your rig>.yaml (docs/bridge.md, the
# procedure). Every field below must be given (in bridge, fd, data_bitrate,
# reconnect_period_s, status_rate_hz, sensor_seq_window, sensor_resync_samples and
# implausible_samples_max may be left out); a missing, unknown or out-of-range
# one stops the run before anything starts, naming it. SI units. These values are
# the bench preset's cylinder behind the suite's DAQ (config/elhs_bench.dbc): check
# each against your rig's data sheets and calibration before the first arm.
rig:
  # a name for the runs and bags of this rig: letters, digits, - and _
  name: example

# the bus, the valve, the calibration of every channel, the trips and watchdogs
bridge:
  # python-can interface; one of virtual, udp, remote, socketcan, pcan, kvaser, vector, slcan, ixxat, gs_usb, socketcand
  interface: socketcan
  # python-can channel (virtual: a name; udp: LOCAL_PORT>PEER_PORT; remote: ws://127.0.0.1:PORT/; socketcan: can0...)
  channel: can0
  # CAN bit rate (nominal) [bit/s]; in [10000, 1e+06]
  bitrate: 1000000
  # CAN FD where the interface has it
  fd: false
  # CAN FD data-phase bit rate [bit/s]; in [10000, 8e+06]
  data_bitrate: 2000000
  # frame layout (empty: config/elhs_bench.dbc)
  dbc_file: ''
  # the valve: daq (VALVE_SETPOINT frames to the DAQ's analogue output) or canopen (a CiA 408 valve: state machine 0x6040/0x6041, setpoint 0x6300 by RPDO + SYNC); one of daq, canopen
  backend: daq
  # real time: no fresh valid command for this long -> safe, fault latched [s]; in [0.0001, 1]
  command_timeout_s: 0.005
  # a sensor frame silent for this long -> its fields invalid, safe, fault [s]; in [0.0001, 1]
  sensor_timeout_s: 0.005
  # a sensor frame more than this many samples ahead of the last one, or behind it,
  # is refused (a replay, a corrupt counter) [samples]; in [1, 1000]
  sensor_seq_window: 3
  # samples of a new sequence, once the old one fell silent, that a DAQ restart takes
  # to be adopted [samples]; in [2, 1000]
  sensor_resync_samples: 5
  # this many implausible samples in a row (limits.*: range, rate, acceleration,
  # above supply) while armed latch a fault [samples]; in [1, 1000]
  implausible_samples_max: 10
  # command clamp [V]; in (0, 10]
  max_command_v: 10.0
  # largest command change per second (10 V in 2 ms) [V/s]; > 0
  slew_rate_v_s: 5000.0
  # soft limit: below it a command that retracts further is cut to 0 [m]
  soft_stroke_min_m: -0.0015
  # soft limit: above it a command that extends further is cut to 0 [m]
  soft_stroke_max_m: 0.0215
  # any pressure above this trips the bridge (safe, fault latched) [Pa]; > 0
  over_pressure_pa: 20000000.0
  # the DAQ's own output watchdog (DAQ_CONFIG): no valid setpoint -> 0 V [ms]; in [1, 1000]
  output_watchdog_ms: 20
  # after a bus fault, try to reopen the interface this often [s]; in [0.01, 60]
  reconnect_period_s: 0.5
  # rate of bridge_status [Hz]; in [10, 1000]
  status_rate_hz: 20.0
  # position sensor (SXM30 class: 0-10 V over 0-500 mm): SI value per volt [m/V]; > 0
  position_gain: 0.05
  # position: voltage of the value 0 [V]; in [0, 10]
  position_offset_v: 5.0
  # position: lowest valid voltage (below: broken wire) [V]; in [0, 10]
  position_min_v: 0.05
  # position: highest valid voltage (above: failed sensor) [V]; in [0, 10]
  position_max_v: 9.95
  # P1 transducer (MPM4150 class: 0-10 V over 0-30 MPa): SI value per volt [Pa/V]; > 0
  p1_gain: 3000000.0
  # p1: voltage of the value 0 [V]; in [0, 10]
  p1_offset_v: 0.0
  # p1: lowest valid voltage (below: broken wire) [V]; in [0, 10]
  p1_min_v: 0.0
  # p1: highest valid voltage (above: failed sensor) [V]; in [0, 10]
  p1_max_v: 9.99
  # P2 transducer (MPM4150 class): SI value per volt [Pa/V]; > 0
  p2_gain: 3000000.0
  # p2: voltage of the value 0 [V]; in [0, 10]
  p2_offset_v: 0.0
  # p2: lowest valid voltage (below: broken wire) [V]; in [0, 10]
  p2_min_v: 0.0
  # p2: highest valid voltage (above: failed sensor) [V]; in [0, 10]
  p2_max_v: 9.99
  # supply transducer (MPM4150 class): SI value per volt [Pa/V]; > 0
  supply_gain: 3000000.0
  # supply: voltage of the value 0 [V]; in [0, 10]
  supply_offset_v: 0.0
  # supply: lowest valid voltage (below: broken wire) [V]; in [0, 10]
  supply_min_v: 0.0
  # supply: highest valid voltage (above: failed sensor) [V]; in [0, 10]
  supply_max_v: 9.99

# the plant model of this rig (make identify fills it from recorded bags)
model:
  # moving mass m (Table 1) [kg]; > 0
  mass_kg: 4.5
  # viscous damping B (Table 1) [N s/m]; >= 0
  viscous_damping_n_s_m: 450.0
  # piston area A (Table 1) [m^2]; > 0
  area_m2: 0.0004
  # effective bulk modulus beta_e (Table 1) [Pa]; > 0
  bulk_modulus_pa: 1250000000.0
  # valve flow gain k_q (Table 1) [m^3/(s V sqrt(Pa))]; > 0
  valve_gain_m3_s_v_sqrt_pa: 3.2e-08
  # supply pressure P_s (Table 1) [Pa]; > 0
  supply_pressure_pa: 16000000.0
  # return pressure P_r [Pa]; >= 0
  return_pressure_pa: 100000.0
  # control volume V_c (Table 1) [m^3]; > 0
  control_volume_m3: 6.0e-05
  # leakage coefficient C_t (Table 1) [m^5/(N s)]; >= 0
  leakage_m5_n_s: 1.2e-11

# what a plausible measurement is on this rig: beyond it, the safe command
limits:
  # lowest plausible position: the stroke's lower end with a margin [m]
  position_min_m: -0.0125
  # highest plausible position: the stroke's upper end with a margin [m]
  position_max_m: 0.0325
  # highest plausible chamber or supply pressure (lowest: 0) [Pa]; > 0
  pressure_max_pa: 25000000.0
  # largest physical rod speed: a bigger step in one period is a glitch [m/s]; > 0
  velocity_max_m_s: 5.0
  # position step allowed beyond velocity_max_m_s * period (noise, ADC) [m]; >= 0
  glitch_tolerance_m: 0.0005
  # largest physical rod acceleration (P_s * A / m with margin): a position farther
  # from the one the last speed predicts is a glitch [m/s^2]; > 0
  acceleration_max_m_s2: 2000.0
  # a chamber or supply pressure above model.supply_pressure_pa plus this is a sensor
  # fault [Pa]; >= 0
  supply_margin_pa: 1500000.0
  # largest physical chamber pressure rate (beta_e / V_c * Q_max with margin; hoses
  # make it far lower) [Pa/s]; > 0
  pressure_rate_max_pa_s: 30000000000.0

# the valve side's safe stop when the commands cannot be trusted (a command timeout, a
# foreign publisher): a category 2 stop, a position hold where the rod was; without a
# trusted position, category 0 (0 V, Enable 0, hydraulics off). docs/safety.md
safe_stop:
  # gain of the safe stop's position hold (0: no hold, every safe stop puts the valve
  # at null); keep the hold loop far below the hydraulic resonance: gain x
  # k_q sqrt(P_s / 2) / A (here 90 1/s) well under 2 zeta w_h [V/m]; >= 0
  hold_gain_v_m: 400.0
  # largest command of the safe stop's position hold [V]; in [0, 10]
  hold_max_v: 2.0

# the controller of this rig and its gains (make tune PARAMS=... on the identified
# model; these: the tuned pidff of config/tuned_gains.yaml on the bench model)
controller:
  name: pidff
  # saturation of the command [V]; in (0, 10]
  u_max_v: 10.0
  pidff:
    # proportional gain [V/m]; > 0
    kp: 471.9837514919243
    # integral gain [V/(m s)]; >= 0
    ki: 11133.244317613127
    # derivative gain [V s/m]; >= 0
    kd: 1.4698890177758053e-05
    # velocity feed-forward of the reference [V s/m]; >= 0
    kv: 3.172410639378018
