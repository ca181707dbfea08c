# Parameters of the simulator node (ROS 2 parameter file); the node's defaults ARE this file.
#   ros2 run scara_sim sim --ros-args -p timing:=realtime -p payload_mass:=3.76 -p payload_inertia:=0.012
/**:
  ros__parameters:
    timing: lockstep          # lockstep: sample k+1 only after the command answering sample k
                              # realtime: 200 Hz from the wall clock, latest command applied
    sub_steps: 4              # RK4 sub-steps per 5 ms sample
    payload_mass: 0.0         # Mp [kg] (paper: 0 or 3.76)
    payload_inertia: 0.0      # Ip [kg m^2] (paper: 0 or 0.012)
    initial_position: [0.0, 0.0]   # rad, at rest
    quantise: true            # report positions in whole resolver counts (38,400 / 25,600 per rev)
    velocity_measurement: difference   # difference of reported positions / T | true
    coulomb_friction: true    # Coulomb friction and stiction (T1 = 3.2, T2 = 0.17 N m)
    viscous_friction: true
    friction_scale:           # x the model's friction (scara.yaml): robustness studies
      coulomb: 1.0
      viscous: 1.0

    duration: 0.0             # s of simulated time, then exit 0; 0 = run until stopped
    startup_timeout: 60.0     # s (wall) to wait for the controller (and planner) to appear
    command_timeout: 10.0     # s (wall), lockstep: no command for the current sample -> exit 1
    republish_timeout: 0.1    # s (wall), lockstep: the current sample again when its command is late
                              # (a datagram lost between hosts); 0 = never
    min_clock_subscribers: 1  # lockstep: start once this many nodes listen to /clock (the planner)
    min_state_subscribers: 1  # lockstep: ... and this many to joint_states (2 with a recorder)
    start_delay: 0.0          # s (wall) to wait after that, so late discoveries settle (recorders)
    autostart: true           # lockstep: false = sample 0 also waits for ~/start (a runner that checked
                              # that every node of the run matched the others first)
    max_rate: 0.0             # lockstep: at most this many times real time; 0 = as fast as possible
    watchdog_samples: 2       # realtime: a command answering a sample more than 2 samples before the newest
                              # (by its header stamp) is stale; a sample without a fresh one -> zero torque
    progress_interval: 0.0    # s (wall) between "simulated t s" log lines; 0 = none

    # A tip force from parameters (deterministic experiments); duration 0 = none.
    disturbance:
      force: [0.0, 0.0]       # N
      frame: link             # base | link (x along the upper link, y perpendicular)
      start: 0.0              # s
      duration: 0.0           # s
