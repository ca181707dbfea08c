# Parameters of the hardware bridge (ROS 2 parameter file); the node's defaults ARE this file.
#   ros2 run scara_hardware hardware_bridge --ros-args -p transport:=serial -p serial_port:=/dev/ttyUSB0
/**:
  ros__parameters:
    backend: link             # link: the project's I/O board; canopen: CiA 402 drives (below)
    transport: udp            # udp | serial
    address: 127.0.0.1        # udp: the board
    port: 9750                # udp: the board's port
    local_port: 0             # udp: our port (0 = any)
    serial_port: /dev/ttyUSB0 # serial
    baud: 921600              # serial
    key_file: ''              # the arm's link secret (owner-only); '' = the default key, created on first use
    allow_unauthenticated: false   # true: the outputs may be enabled over a link without a key
    takeover: false                # true: take the arm from another PC whose session is alive

    offsets: [0.0, 0.0]       # rad added after counts -> rad (the arm's zero)
    signs: [1, 1]             # +1 / -1: counter direction relative to the joint's
    # Derived from scara_model's scara.yaml unless set here (a real arm's factory values are
    # overrides, e.g. -p counts_per_rev:=[38400,25600]): counts_per_rev, volts_per_newton_metre
    # (the drives' full-scale volts / torque limit), position_lower, position_upper.
    speed_limits: [3.5, 4.5]  # rad/s: the shipped paths' peak joint speeds (1.61, 2.10) x 2, rounded up
                              # (bridge_settings.py derives it; the motors' own: 18.8, 28.3)

    watchdog_samples: 20      # samples (100 ms, as EtherCAT's default sync-manager watchdog) since the sample
                              # the newest fresh command answered, while enabled -> latched fault, controlled stop.
                              # A PC that is not real-time stalls tens of ms (measured here: 20-30 ms every 0.5 s)
    command_age_samples: 2    # a command answering a sample more than 2 samples before the newest (by its header
                              # stamp) is stale: refused, counted, missing for the watchdog
    standstill_speed: 0.05    # rad/s: a controlled stop ends (0 V) once every joint is this slow
    brake_timeout: 0.5        # s: the longest controlled stop (2x the 0.25 s from the speed limits), then 0 V
    brake_deceleration: [30.0, 60.0]  # rad/s^2 asked of each joint in a controlled stop (board link)
    brake_time_constant: 0.02 # s: near standstill deceleration = speed / this (4 samples: well damped)
    link_timeout: 0.25        # s without a status frame -> link lost (timeout counted), reconnect; the board's
                              # own watchdog has already put the outputs to 0 V by then
    reconnect_max_backoff: 2.0   # s, back-off doubles from 0.05 s up to this
    diagnostics_period: 1.0   # s between /diagnostics messages
    publish_clock: false      # true: /clock from the board's sample time; run the planner and the
                              # controller with timing:=lockstep and they follow the board exactly

    # CANopen (backend: canopen): CiA 402 servo drives, cyclic synchronous torque.  The bus, the
    # master and each drive are described in the bus file; the parameters below override it when set.
    bus_file: ''              # '' = share/scara_cia402/config/canopen_bus.yaml
    can_interface: ''         # python-can interface: socketcan; udp_multicast between processes (the emulator)
    can_channel: ''           # socketcan: the interface (can0); udp_multicast: the multicast group
    bitrate: 0                # bit/s (socketcan; set the interface's own with ip link)
    can_port: 0               # udp_multicast: the UDP port, one bus per port
    node_ids: [0, 0]          # the drives of joints 1 and 2
    eds_files: ['', '']       # each drive's EDS/DCF
    heartbeat_time: 0.0       # s, the drives' heartbeat producer time (written by SDO at start-up)
    heartbeat_timeout: 0.0    # s without a drive's heartbeat -> heartbeat fault, every torque to zero
    allow_unwatched_drives: false  # true: accept drives that cannot watch the bridge's heartbeat
    sync_hold: 0.0            # s a SYNC may wait for the last sample's command (board-synchronous runs
                              # on the emulator; a real bus keeps its period: 0)

    # The real-time loop (opt-in): the board link's thread or the SYNC thread.
    realtime:
      priority: 0             # SCHED_FIFO 1..99 (0: off); needs CAP_SYS_NICE or an rtprio limit
      lock_memory: false      # mlockall; needs CAP_IPC_LOCK or a memlock limit
      cpus: ''                # taskset-style CPU list of the loop thread ('' = any)
      freeze_gc: false        # gc.freeze() and no automatic collection
