# Parameters of the planner node (ROS 2 parameter file); the node's defaults ARE this file.
#   ros2 run path_planner planner --ros-args -p path:=hexagon -p v_max:=0.4
/**:
  ros__parameters:
    path: square            # square | triangle | hexagon | polygon | vertices | joint
    centre: [0.35, 0.0]     # m, polygons
    rotation: 0.0           # rad, polygons (0: first side horizontal at the bottom)
    sides: 4                # path=polygon
    side_length: 0.0        # m; 0 = the preset's (square 0.2, triangle 0.2, hexagon 0.1)
    circumradius: 0.0       # m, path=polygon, instead of side_length
    vertices: [0.0]         # path=vertices: flat list x0, y0, x1, y1, ... [m]
    closed: true            # return to the first vertex
    repeat: 1               # times round the path
    v_max: 0.2              # m/s, LSPB cruise speed
    accel_fraction: 0.16666666666666666   # of each side's length (paper: 1/6)
    decel_fraction: 0.16666666666666666
    dwell: 0.0              # s at each vertex
    end_hold: 0.5           # s holding the last pose at the end
    elbow: 1                # +1: sin(theta2) >= 0 (the paper's formula), -1: the mirror branch
    singularity_margin: 0.01   # m, minimum distance from the singular workspace boundary
    speed_fraction: 1.0     # fraction of the motors' speed limits the path may use
    start_from_joint_states: false   # plan from the arm's pose (straight move to the first vertex)

    joint:                  # path=joint: 7th-order move start -> goal, then hold (paper §4)
      start: [0.0, 0.0]     # rad
      goal: [1.0, 1.0]      # rad
      move_time: 1.5        # s
      hold: 2.0             # s

    timing: lockstep        # lockstep: one reference per /clock tick, same stamp | realtime: 200 Hz wall clock
    lookahead: 0.05         # s, realtime: publish each reference this far ahead of its time (stamped
                            # with it), so the controller interpolates at every state's stamp and
                            # planner stalls shorter than this never reach the arm
    min_reference_subscribers: 1   # lockstep: follow /clock once this many listen to joint_reference
                                   # (the controller; 2 with a recorder, so it misses nothing)
    autostart: true         # start at once (else wait for ~/start)
    exit_when_done: false   # exit with code 0 after the last sample (scripted experiments)
