# Tuned fuzzy_pd controller: scripts/tune --law fuzzy_pd --feedforward none --trials 300 --jobs 2
# seed 1, 300 trials, sampler tpe, trial 281, objective 112.008 (sum of ISE / resolver floor + hold counts beyond 1)
# budget: torque-rate RMS of tau - tau_path <= [5.0, 1.0] N m (run and hold), <= 5 PD <-> PID per s of hold, saturation <= 1% of samples; robust over friction x[1.0, 0.7, 1.3]
/**:
  ros__parameters:
    controller: fuzzy_pd
    scaling:
      error:
      - 0.003201486823466416
      - 0.003322969534769817
      error_rate:
      - 0.6665665788625996
      - 0.6123919458766217
      output:
      - 50.2005603848407
      - 5.932615646785708
