# Parameters of the hardware bridge (ROS 2 parameter file); the node's defaults ARE this file.
#   ros2 run scara_sim hardware_bridge --ros-args -p transport:=serial -p serial_port:=/dev/ttyUSB0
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
    # (the drives' full-scale volts / torque limit), position_lower, position_upper, speed_limits.

    watchdog_samples: 20      # board samples (100 ms, as EtherCAT's default sync-manager watchdog) without a
                              # fresh joint_commands while enabled -> 0 V, latched fault.  A PC that is not
                              # real-time stalls tens of ms (measured here: 20-30 ms every 0.5 s)
    link_timeout: 0.25        # s without a status frame -> link lost (timeout counted), reconnect; the board's
                              # own watchdog has already put the outputs to 0 V by then
    reconnect_max_backoff: 2.0   # s, back-off doubles from 0.05 s up to this
    diagnostics_period: 1.0   # s between /diagnostics messages
    publish_clock: false      # true: /clock from the board's sample time; run the planner and the
                              # controller with timing:=lockstep and they follow the board exactly

    # CANopen (backend: canopen): CiA 402 servo drives, cyclic synchronous torque.  The bus, the
    # master and each drive are described in the bus file; the parameters below override it when set.
    bus_file: ''              # '' = share/scara_sim/config/canopen_bus.yaml
    can_interface: ''         # python-can interface: socketcan; udp_multicast between processes (the emulator)
    can_channel: ''           # socketcan: the interface (can0); udp_multicast: the multicast group
    bitrate: 0                # bit/s (socketcan; set the interface's own with ip link)
    can_port: 0               # udp_multicast: the UDP port, one bus per port
    node_ids: [0, 0]          # the drives of joints 1 and 2
    eds_files: ['', '']       # each drive's EDS/DCF
    heartbeat_time: 0.0       # s, the drives' heartbeat producer time (written by SDO at start-up)
    heartbeat_timeout: 0.0    # s without a drive's heartbeat -> heartbeat fault, every torque to zero
    allow_unwatched_drives: false  # true: accept drives that cannot watch the bridge's heartbeat

    # The real-time loop (opt-in): the board link's thread or the SYNC thread.
    realtime:
      priority: 0             # SCHED_FIFO 1..99 (0: off); needs CAP_SYS_NICE or an rtprio limit
      lock_memory: false      # mlockall; needs CAP_IPC_LOCK or a memlock limit
      cpus: ''                # taskset-style CPU list of the loop thread ('' = any)
      freeze_gc: false        # gc.freeze() and no automatic collection
