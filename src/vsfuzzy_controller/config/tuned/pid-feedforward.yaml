# Tuned pid controller: scripts/tune --law pid --feedforward model --trials 300 --jobs 2 --warm-start pid-feedforward.yaml
# seed 1, 300 trials, sampler tpe, trial 228, objective 9.34048 (sum of ISE / resolver floor + hold counts beyond 1)
# budget: torque-rate RMS of tau - tau_path <= [5.0, 1.0] N m (run and hold), <= 5 PD <-> PID per s of hold, saturation <= 1% of samples; robust over friction x[1.0, 0.7, 1.3]
# with the model's feedforward: set feedforward.payload to the payload in the arm (the model's named payloads; tuned with each scenario's own)
/**:
  ros__parameters:
    controller: pid
    feedforward:
      coulomb_band: 0.024208389645763564
      mode: model
    pid:
      kp:
      - 10183.90928550408
      - 1145.7091792087137
      ki:
      - 48868.60979703498
      - 140.6706916773607
      kd:
      - 132.63120894796745
      - 12.961696831405186
