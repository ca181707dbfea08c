# CANopen bus description of the arm's two CiA 402 drives (cyclic synchronous torque).
# The hardware bridge (backend: canopen) reads it at start-up; its parameters override it when set
# (can_interface, can_channel, bitrate, can_port, node_ids, eds_files, heartbeat_time,
# heartbeat_timeout).  docs/hardware.md explains every key and what happens on each fault.
bus:
  interface: socketcan      # python-can interface (udp_multicast: the emulator between processes)
  channel: can0             # socketcan: the interface; udp_multicast: the multicast group
  bitrate: 1000000          # bit/s
  port: 0                   # udp_multicast only: the UDP port (0: python-can's default)
master:
  node_id: 127              # the bridge's heartbeat is COB-ID 0x700 + this
  heartbeat_time: 0.02      # s, the bridge's heartbeat period (sent by the SYNC thread)
defaults:                   # every drive's, unless the drive says otherwise
  eds: scara_drive.eds      # EDS or DCF, relative to this file (a DCF's values are downloaded)
  heartbeat_time: 0.02      # s, the drive's heartbeat producer time (0x1017)
  heartbeat_timeout: 0.2    # s, a drive silent this long is a fault (10 of its periods)
  master_timeout: 0.2       # s, the drive's consumer of the bridge's heartbeat (0x1016): 10 of its periods
  abort_connection_option: 3  # 0x6007 when the bridge's heartbeat stops: 1 fault, 2 disable voltage, 3 quick stop
  quick_stop_option: 2      # 0x605A: brake on the quick-stop ramp, then SWITCH ON DISABLED
  quick_stop_timeout: 1.0   # s, a quick stop still ramping after this is a fault
drives:
  - joint: 1
    node_id: 1
    # identity: {vendor_id: 0x00000000, product_code: 0x00000000}   # checked against 0x1018
    # scale: {counts_per_rev: 38400, sign: 1, offset: 0.0}           # else the bridge's parameters
    # sdo: [[0x6085, 0, 1000000]]                                    # [index, sub-index, value]
  - joint: 2
    node_id: 2
