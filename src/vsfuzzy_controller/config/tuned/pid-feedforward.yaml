# Tuned pid controller: scripts/tune --law pid --feedforward model --identification payload_friction --impact-budget 18.2 --fixed 'stiffening.band=[0.0008, 0.001]' --fixed 'stiffening.kp=[5000.0, 1000.0]' --fixed 'stiffening.kd=[120.0, 15.0]' --trials 300 --jobs 1 --warm-start pid-feedforward.yaml
# seed 1, 300 trials, sampler tpe, trial 202, objective 0.714644 (sum of ISE / exact floor + hold counts beyond 1)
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
    controller: pid
    feedforward:
      coulomb_band: 0.0029945607205165794
      mode: model
    identification:
      filter_bandwidth: 5.8442431991185275
      forgetting: 0.9985621282001168
      mode: payload_friction
      min_speed: 0.15
    pid:
      kp:
      - 2494.510936229977
      - 231.98398503429436
      ki:
      - 9883.77310715376
      - 6.543070443319072
      kd:
      - 58.021435006968865
      - 7.087940517047299
