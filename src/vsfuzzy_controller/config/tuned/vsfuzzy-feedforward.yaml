# Tuned vsfuzzy controller: scripts/tune --law vsfuzzy --feedforward model --identification payload_friction --trials 300 --jobs 2 --warm-start fuzzy_pd-feedforward.yaml
# seed 1, 300 trials, sampler tpe, trial 225, objective 0.622158 (sum of ISE / exact floor + hold counts beyond 1)
# budget: torque-rate RMS of tau - tau_path <= [5.0, 1.0] N m (run and hold), <= 5 PD <-> PID per s of hold, saturation <= 1% of samples; robust over friction x[1.0, 0.7, 1.3]
# with the model's feedforward and online identification (payload_friction): tuned with the payload unknown to the model
/**:
  ros__parameters:
    controller: vsfuzzy
    feedforward:
      coulomb_band: 0.003561966009146764
      mode: model
    identification:
      filter_bandwidth: 6.710647466197579
      forgetting: 0.9993319657873931
      mode: payload_friction
      min_speed: 0.15
    switching:
      mode: never
      threshold:
      - 7.59871394687672e-06
      - 3.145235614770435e-05
      max_steady_state_error:
      - 0.009229681801353551
      - 0.0034016920101708277
    scaling:
      error:
      - 0.019350798133103708
      - 0.02077334159124862
      error_rate:
      - 0.37995806190314074
      - 0.6748181620084727
      output:
      - 32.453417184201626
      - 5.540187709579225
      error_integral:
      - 0.0006560706628832675
      - 0.007632792671232686
