# Tuned pid controller: scripts/tune --law pid --trials 300 --jobs 2 --seed 1
# seed 1, 300 trials, sampler tpe, trial 289, objective 0.226508
# budget: torque-rate RMS <= [5.0, 1.0] N m, saturation <= 1% of samples; robust over friction x[1.0, 0.7, 1.3]
/**:
  ros__parameters:
    controller: pid
    pid:
      kp:
      - 18211.411020877844
      - 1402.5388835713372
      ki:
      - 93.96449467794152
      - 82.19196940965948
      kd:
      - 122.81829603970839
      - 3.8674826005387613
