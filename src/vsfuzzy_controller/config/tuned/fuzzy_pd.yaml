# Tuned fuzzy_pd controller: scripts/tune --law fuzzy_pd --trials 300 --jobs 2 --seed 1
# seed 1, 300 trials, sampler tpe, trial 298, objective 0.209565
# budget: torque-rate RMS <= [5.0, 1.0] N m, saturation <= 1% of samples; robust over friction x[1.0, 0.7, 1.3]
/**:
  ros__parameters:
    controller: fuzzy_pd
    scaling:
      error:
      - 0.0037162704500559025
      - 0.005248937139058437
      error_rate:
      - 0.7384453240377326
      - 0.6388933119464278
      output:
      - 64.0356078139102
      - 6.765298416739095
