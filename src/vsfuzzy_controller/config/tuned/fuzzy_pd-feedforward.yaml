# Tuned fuzzy_pd controller: scripts/tune --law fuzzy_pd --feedforward model --identification payload_friction --impact-budget 18.2 --fixed 'stiffening.band=[0.0008, 0.001]' --fixed 'stiffening.kp=[5000.0, 1000.0]' --fixed 'stiffening.kd=[120.0, 15.0]' --trials 300 --jobs 1 --warm-start fuzzy_pd-feedforward.yaml
# seed 1, 300 trials, sampler tpe, trial 292, objective 0.612452 (sum of ISE / exact floor + hold counts beyond 1)
# budget: torque-rate RMS of tau - tau_path <= [5.0, 1.0] N m (run and hold), <= 5 PD <-> PID per s of hold, saturation <= 1% of samples; robust over friction x[1.0, 0.7, 1.3]; impact ISE <= 18.2 mm^2 s
# with the model's feedforward and online identification (payload_friction): tuned with the payload unknown to the model
/**:
  ros__parameters:
    stiffening:
      band:
      - 0.0008
      - 0.001
      kd:
      - 120.0
      - 15.0
      kp:
      - 5000.0
      - 1000.0
    controller: fuzzy_pd
    feedforward:
      coulomb_band: 0.002375412667024245
      mode: model
    identification:
      filter_bandwidth: 8.671070342485418
      forgetting: 0.9989659849619189
      mode: payload_friction
      min_speed: 0.15
    scaling:
      error:
      - 0.03647059745018852
      - 0.016602534594136215
      error_rate:
      - 0.4911436374511254
      - 0.4817857988595917
      output:
      - 40.102721218165414
      - 4.295514636055843
