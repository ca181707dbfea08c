# Tuned vsfuzzy controller: scripts/tune --law vsfuzzy --feedforward model --identification payload_friction --impact-budget 18.2 --fixed 'stiffening.band=[0.0008, 0.001]' --fixed 'stiffening.kp=[5000.0, 1000.0]' --fixed 'stiffening.kd=[120.0, 15.0]' --trials 300 --jobs 1 --warm-start vsfuzzy-feedforward.yaml
# seed 1, 300 trials, sampler tpe, trial 287, objective 0.700156 (sum of ISE / exact floor + hold counts beyond 1)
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
    controller: vsfuzzy
    feedforward:
      coulomb_band: 0.002588391469793404
      mode: model
    identification:
      filter_bandwidth: 5.47626848848683
      forgetting: 0.998881039184745
      mode: payload_friction
      min_speed: 0.15
    switching:
      mode: never
      threshold:
      - 5.147818009795315e-06
      - 8.838151845213778e-06
      max_steady_state_error:
      - 0.005861874044839753
      - 0.009441859282365236
    scaling:
      error:
      - 0.017977936059831175
      - 0.03061188814875064
      error_rate:
      - 0.41522395484641567
      - 0.7971349874238235
      output:
      - 32.14514764122966
      - 9.186107773254392
      error_integral:
      - 0.00014739363095675446
      - 0.004434858437653478
