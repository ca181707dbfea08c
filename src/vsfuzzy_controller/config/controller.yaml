# Parameters of the controller node (ROS 2 parameter file).  Pass it, or a copy, with
#   ros2 run vsfuzzy_controller controller --ros-args --params-file controller.yaml
# The node's defaults ARE this file (installed under share/vsfuzzy_controller/config/).
/**:
  ros__parameters:
    controller: vsfuzzy          # vsfuzzy | fuzzy_pd | pid
    timing: lockstep             # lockstep: pair joint_states and joint_reference by stamp
                                 # realtime: answer each joint_states with the freshest reference
    max_reference_age: 0.05      # s, realtime: an older reference is refused (zero torque)
    reference_interpolation: true   # realtime: reference interpolated at each state's stamp
    pairing_window: 400          # samples kept while waiting for the partner message (lockstep); a
                                 # stamp further ahead of the last answered sample is rejected
    plausibility:                # inputs no arm can produce are rejected, zero torque, counted
      position_margin: 0.5       # rad beyond the joint limits (scara.yaml) for joint_states
      speed_factor: 2.0          # x the speed limits, for joint_states and joint_reference

    # Paper Table 1: the physical value mapped to 1.0, per joint [base, upper].
    scaling:
      error: [0.30, 0.10]              # rad
      error_rate: [4.0, 4.0]           # rad/s
      error_integral: [3.0e-4, 8.0e-4] # rad s
      output: [145.0, 9.8]             # N m per unit of U (paper §3 / Table 1: u1 = 145 U, u2 = 9.8 U)

    # Steady-state detection (paper §2.2; values are the project's own).
    switching:
      mode: crisp                                 # crisp (paper) | soft (membership blends PD and PID)
      threshold: [3.0e-5, 3.0e-5]                 # rad, |e(k) - e(k-1)| below it
      max_steady_state_error: [0.01, 0.005]       # rad, |e(k)| below it
      soft:                                       # mu = min(ramp(|e(k) - e(k-1)|), ramp(|e|)): 1 up
        rate_full: [1.5e-5, 1.5e-5]               # to "full", 0 from "zero" [rad]; chosen on the
        rate_zero: [4.8e-4, 1.2e-4]               # 200 mm/s square for the smoothest torque that
        error_full: [0.0025, 0.001]               # still ends within 2 counts (README)
        error_zero: [0.01, 0.0025]

    error_rate_source: difference   # difference: (e(k)-e(k-1))/T (paper) | velocity: theta_dot_d - theta_dot
    surface: paper                  # paper: 21x21 + 11x11x21 tables | fine: tables at fine_step | direct
    fine_step: 0.02                 # step of the fine tables
    rules_file: ''                  # empty: the paper's rules (vsfuzzy_inference's data/paper_rules.yaml)
    shape:                          # the sets reshaped (the tuner's --tune-surface); 0.5 = the paper's
      output: 0.5                   # output singletons NS / PS at -+ this
      error: 0.5                    # E's NS / PS centres at -+ this (the partition reshaped with them)
      error_rate: 0.5               # DE's likewise

    # PID baseline: the fair tuner's result (scripts/tune --law pid --trials 300 --jobs 2 --seed 1, the
    # same objective, budget and trials as every other law; config/tuned/pid.yaml and
    # vsfuzzy_controller/data/pid_tuning.md).
    pid:
      kp: [18211.411020877844, 1402.5388835713372]   # N m/rad
      ki: [93.96449467794152, 82.19196940965948]     # N m/(rad s)
      kd: [122.81829603970839, 3.8674826005387613]   # N m s/rad
      derivative: error        # error | measurement
      anti_windup: conditional # conditional | back_calculation | none
      tracking_time: [0.05, 0.05]   # s, back-calculation time constant
    # Beyond a band of the error (every law): a PD on the part of the error beyond it; kp = kd = 0:
    # off.  A push leaves the band, tracking does not (a few counts).
    stiffening:
      band: [0.001, 0.001]     # rad
      kp: [0.0, 0.0]           # N m/rad
      kd: [0.0, 0.0]           # N m s/rad
    # Model-based feedforward (every law): none | model.  model adds the robot model's inverse
    # dynamics of the desired trajectory (joint_reference_acceleration from the planner).
    feedforward:
      mode: none
      payload: none            # the payload the model assumes: none | paper (the model's names)
      coulomb_band: 0.05       # rad/s: Coulomb friction smoothed as tanh(omega / band)
      interval: mean           # mean: the inverse dynamics averaged over each hold interval
                               # (reference_interval's quadrature nodes) | mid_sample: once at the
                               # middle with the mean acceleration (joint_reference_acceleration)
    # Online identification of the model the feedforward uses (needs feedforward.mode: model):
    # recursive least squares on the momentum form of the dynamics, torque and regressor low-passed
    # alike; estimates on model_estimates, ~/reset_estimates back to feedforward.payload's values.
    identification:
      mode: none               # none | payload (Mp, Ip) | payload_friction (also Tc_j, b_j)
      signal: measured         # measured: the readings | desired: the reference
      forgetting: 0.998        # per updating sample
      initial_std: [5.0, 0.05, 3.2, 0.17, 0.24, 0.035]  # Mp kg, Ip kg m^2, Tc N m, b N m s/rad
      filter_bandwidth: 8.0    # Hz, the low-pass on torque and regressor
      min_speed: 0.15          # rad/s: a joint's equation only while it moves (stiction at rest)
      excitation_threshold: 0.01   # ||Y_j initial_std|| / torque limit below it: held
      torque_noise: [1.0, 0.1]     # N m, std of the filtered torque residual per joint
      max_payload_mass: 20.0   # kg
      max_payload_inertia: 1.0 # kg m^2
      friction_factor: 3.0     # friction estimates in [0, this x the model's]
    # What a reading means (every law): the counter's semantics and the position taken from it.
    resolver:
      counter: floor           # floor: angle in [reading, reading + q) (the board, the sim) | round
      unbiased: true           # the middle of the count (floor: reading + q/2) instead of the reading
    # A state observer between counts (every law): none | model (the feedforward's model and payload
    # predict from the commanded torque; each reading projects the prediction into its count).
    observer:
      mode: none
      max_counts: 2.0          # a prediction further outside the count: the unbiased reading instead
      velocity_gain: 0.1       # velocity corrected by this x (the projection) / T (0.5 oscillates)
    # The real-time loop (opt-in; the executor's thread, in real-time timing above all).  Refused at
    # start-up with the reason when not permitted; late answers on /diagnostics (real-time timing).
    realtime:
      priority: 0              # SCHED_FIFO 1..99 (0: off); needs CAP_SYS_NICE or an rtprio limit
      lock_memory: false       # mlockall; needs CAP_IPC_LOCK or a memlock limit
      cpus: ''                 # taskset-style CPU list ('' = any)
      freeze_gc: false         # gc.freeze() and no automatic collection
