# Tuned vsfuzzy controller: scripts/tune --law vsfuzzy --trials 300 --jobs 2 --seed 1
# seed 1, 300 trials, sampler tpe, trial 286, objective 0.219235
# budget: torque-rate RMS <= [5.0, 1.0] N m, saturation <= 1% of samples; robust over friction x[1.0, 0.7, 1.3]
/**:
  ros__parameters:
    controller: vsfuzzy
    scaling:
      error:
      - 0.004522542280484337
      - 0.0031184369006740102
      error_rate:
      - 0.3146561072132621
      - 0.9402126940941109
      output:
      - 34.12122616043573
      - 4.522752961428611
      error_integral:
      - 8.951141997602933e-05
      - 7.17512079769997e-05
    switching:
      threshold:
      - 8.752423538123203e-06
      - 5.2599641684766794e-05
      max_steady_state_error:
      - 0.0007579626012620707
      - 0.03628584468405592
