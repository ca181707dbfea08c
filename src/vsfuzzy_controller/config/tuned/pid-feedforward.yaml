# Tuned pid controller: scripts/tune --law pid --feedforward model --identification payload_friction --trials 300 --jobs 2 --warm-start pid-feedforward.yaml
# seed 1, 300 trials, sampler tpe, trial 282, objective 0.9333 (sum of ISE / exact floor + hold counts beyond 1)
# budget: torque-rate RMS of tau - tau_path <= [5.0, 1.0] N m (run and hold), <= 5 PD <-> PID per s of hold, saturation <= 1% of samples; robust over friction x[1.0, 0.7, 1.3]
# with the model's feedforward and online identification (payload_friction): tuned with the payload unknown to the model
/**:
  ros__parameters:
    controller: pid
    feedforward:
      coulomb_band: 0.007142353091320704
      mode: model
    identification:
      filter_bandwidth: 7.380204513492566
      forgetting: 0.9977238563572586
      mode: payload_friction
      min_speed: 0.15
    pid:
      kp:
      - 3944.704241353321
      - 288.9246732408363
      ki:
      - 19983.2956255035
      - 149.16894025712804
      kd:
      - 109.70243637754756
      - 11.520437994121451
