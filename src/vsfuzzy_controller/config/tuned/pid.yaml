# Tuned pid controller: scripts/tune --law pid --feedforward none --trials 300 --jobs 2
# seed 1, 300 trials, sampler tpe, trial 283, objective 76.021 (sum of ISE / resolver floor + hold counts beyond 1)
# budget: torque-rate RMS of tau - tau_path <= [5.0, 1.0] N m (run and hold), <= 5 PD <-> PID per s of hold, saturation <= 1% of samples; robust over friction x[1.0, 0.7, 1.3]
/**:
  ros__parameters:
    controller: pid
    pid:
      kp:
      - 14766.823320007969
      - 1062.5324172107917
      ki:
      - 0.7597619406874224
      - 16241.463233333767
      kd:
      - 115.85597607339523
      - 6.647229463815712
