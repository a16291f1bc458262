# carma_demo_sedan: one CARMA vehicle on real devices, every driver a hardware driver.
#
# The DBC files beside this file are written for this example (they are not an OEM's):
#   powertrain.dbc  the vehicle bus (can0): wheel speed, pedals, ACC switch, the low-level
#                   controller's command and status, the light bar
#   radar.dbc       the forward radar's bus (can1): 16 track slots and a status frame per scan
# The GNSS receiver streams NMEA 0183 over UDP; the OBU takes immediate-forward envelopes on
# UDP 1516 and forwards what it hears to UDP 26789.  docs/HARDWARE.md explains each section
# and how to make a file like this one for another vehicle.
#
# Use it as a vehicle's stack configuration (carma.platform.load_stack_config); the e2e test
# tests/drivers/hardware/test_hw_vehicle_e2e.py runs it against a loopback vehicle.
vehicle: default
characteristics:
  length_m: 4.9
  width_m: 1.9
  max_accel_mps2: 2.0
  max_decel_mps2: 7.0
  actuator_lag_s: 0.6
  radar_offset_m: [2.3, 0.0, 0.5]

drivers:
  gnss:
    driver: hw_gnss_nmea
    params:
      source: udp://0.0.0.0:10110
      rate_hz: 10.0
      uere_m: 1.5

  can:
    driver: hw_can
    params:
      bus: {interface: socketcan, channel: can0}
      dbc_path: carma_demo_sedan/powertrain.dbc
      wheel_speed_unit: km/h
      accel_unit: m/s^2
      yaw_rate_unit: deg/s
      signals:
        wheel_speed: {message: VEHICLE_SPEED, signal: WheelSpeed}
        accel: {message: VEHICLE_SPEED, signal: LongAccel}
        yaw_rate: {message: VEHICLE_SPEED, signal: YawRate}
        brake_position: {message: PEDALS, signal: BrakePedal, scale: 0.01}       # % -> 0..1
        throttle_position: {message: PEDALS, signal: ThrottlePedal, scale: 0.01}
        acc_switch_on: {message: ACC_STATUS, signal: AccMainSwitch}
        driver_override: {message: ACC_STATUS, signal: DriverOverride}

  controller:
    driver: hw_controller_can
    params:
      bus: {interface: socketcan, channel: can0}
      dbc_path: carma_demo_sedan/powertrain.dbc
      control: {command_timeout_s: 0.5}       # limits: the vehicle's (characteristics above)
      command:
        speed_mps: {message: CONTROL_COMMAND, signal: SpeedCmd}
        max_accel_mps2: {message: CONTROL_COMMAND, signal: MaxAccel}
        max_decel_mps2: {message: CONTROL_COMMAND, signal: MaxDecel}
        enable: {message: CONTROL_COMMAND, signal: Enable}
        counter: {message: CONTROL_COMMAND, signal: CmdCounter}
      status:
        robot_enabled: {message: CONTROL_STATUS, signal: RobotEnabled}
        robot_active: {message: CONTROL_STATUS, signal: RobotActive}
        driver_override: {message: CONTROL_STATUS, signal: OverrideActive}
        fault: {message: CONTROL_STATUS, signal: ControllerFault}
        speed_mps: {message: CONTROL_STATUS, signal: MeasuredSpeed}

  lights:
    driver: hw_lights_can
    params:
      bus: {interface: socketcan, channel: can0}
      dbc_path: carma_demo_sedan/powertrain.dbc
      command_message: LIGHTS_COMMAND
      counter_signal: LightsCounter
      modes:                                   # LightBarMode values: see VAL_ in powertrain.dbc
        inactive: {LightBarMode: 0}
        available: {LightBarMode: 1}
        engaged: {LightBarMode: 2}
        platoon_leader: {LightBarMode: 3}
        platoon_follower: {LightBarMode: 4, LightBarFlash: 1}
        takeover: {LightBarMode: 5, LightBarFlash: 1, HazardLights: 1}
      status: {message: LIGHTS_STATUS, signal: LightBarModeShown}
      fault: {message: LIGHTS_STATUS, signal: LightBarFault}

  radar:
    driver: hw_radar_can
    params:
      bus: {interface: socketcan, channel: can1}
      dbc_path: carma_demo_sedan/radar.dbc
      track_messages: ["re:RADAR_TRACK_\\d+"]
      scan_end_message: RADAR_STATUS
      tracks:
        track_id: {signal: TrackId}
        status: {signal: TrackStatus}
        range_m: {signal: TrackRange}
        azimuth_rad: {signal: TrackAngle, scale: -0.017453292519943295}   # deg clockwise -> rad left
        range_rate_mps: {signal: TrackRangeRate}
        width_m: {signal: TrackWidth}
      valid_status: [1, 3]                     # new, updated (coasted tracks are not reported)
      max_range_m: 150.0
      fov_deg: 20.0
      near_range_m: 60.0
      near_fov_deg: 90.0

  steering:
    driver: sim_steering                       # the fake steering driver: its device is the operator

  dsrc:
    driver: hw_dsrc_obu
    params:
      obu_host: 192.168.88.40
      obu_port: 1516
      listen_host: 0.0.0.0
      listen_port: 26789
      tx_format: envelope
      require_rx: false                        # this OBU is silent when nobody is in range

  cellular: null                               # no modem on this vehicle
