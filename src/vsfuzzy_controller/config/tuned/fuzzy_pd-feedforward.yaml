# Tuned fuzzy_pd controller: scripts/tune --law fuzzy_pd --feedforward model --identification payload_friction --trials 300 --jobs 2 --warm-start fuzzy_pd-feedforward.yaml
# seed 1, 300 trials, sampler tpe, trial 290, objective 0.780594 (sum of ISE / exact floor + hold counts beyond 1)
# budget: torque-rate RMS of tau - tau_path <= [5.0, 1.0] N m (run and hold), <= 5 PD <-> PID per s of hold, saturation <= 1% of samples; robust over friction x[1.0, 0.7, 1.3]
# with the model's feedforward and online identification (payload_friction): tuned with the payload unknown to the model
/**:
  ros__parameters:
    controller: fuzzy_pd
    feedforward:
      coulomb_band: 0.0037011156564780517
      mode: model
    identification:
      filter_bandwidth: 4.65091818910003
      forgetting: 0.9998399237139404
      mode: payload_friction
      min_speed: 0.15
    scaling:
      error:
      - 0.0169225069537533
      - 0.01504713899396569
      error_rate:
      - 0.42799193404963937
      - 0.5336134394531675
      output:
      - 49.82485057950439
      - 4.423521880300511
