# Tuned vsfuzzy controller: scripts/tune --law vsfuzzy --feedforward none --trials 300 --jobs 2 --warm-start fuzzy_pd
# seed 1, 300 trials, sampler tpe, trial 246, objective 95.9173 (sum of ISE / resolver floor + hold counts beyond 1)
# budget: torque-rate RMS of tau - tau_path <= [5.0, 1.0] N m (run and hold), <= 5 PD <-> PID per s of hold, saturation <= 1% of samples; robust over friction x[1.0, 0.7, 1.3]
/**:
  ros__parameters:
    controller: vsfuzzy
    switching:
      mode: never
      threshold:
      - 2.8807426893977006e-05
      - 0.0001562920048740447
      max_steady_state_error:
      - 0.015437457154821307
      - 0.012013834925665016
    scaling:
      error:
      - 0.003638379691859811
      - 0.004630214956819642
      error_rate:
      - 0.7552771771505077
      - 1.2547676959748
      output:
      - 63.847396885251044
      - 8.579246402018356
      error_integral:
      - 0.00022851012813259047
      - 0.0008647751150848279
