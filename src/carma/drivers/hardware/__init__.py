"""Drivers for real devices over real protocols; the platform above cannot tell them from
the simulated ones (the same topics, message types, services and capabilities).

* ``hw_can`` (:mod:`.can_bus`): an OEM vehicle bus on python-can, signals from a DBC (cantools);
* ``hw_j1939`` (:mod:`.j1939`): a heavy truck's J1939 bus, PGNs from a DBC;
* ``hw_gnss_nmea`` (:mod:`.gnss_nmea`): an NMEA 0183 receiver on a serial port, UDP or TCP;
* ``hw_dsrc_obu`` (:mod:`.dsrc_obu`): a DSRC OBU over UDP, immediate-forward envelopes or raw frames;
* ``hw_radar_can`` (:mod:`.radar_can`): a CAN radar, tracks mapped from DBC messages;
* ``hw_controller_can``, ``hw_lights_can`` (:mod:`.controller_can`): longitudinal commands with
  a watchdog, robot status from the bus; the CACC light bar and exterior lights from guidance state.

Shared pieces (bad-input counting, bus opening, DBC signal maps) are in :mod:`.common`.
Adding a vehicle is configuration: see docs/HARDWARE.md.
"""
