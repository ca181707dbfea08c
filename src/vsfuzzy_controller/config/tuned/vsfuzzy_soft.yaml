# Tuned vsfuzzy_soft controller: scripts/tune --law vsfuzzy_soft --trials 300 --jobs 2 --seed 1
# seed 1, 300 trials, sampler tpe, trial 253, objective 0.205928
# budget: torque-rate RMS <= [5.0, 1.0] N m, saturation <= 1% of samples; robust over friction x[1.0, 0.7, 1.3]
/**:
  ros__parameters:
    controller: vsfuzzy
    switching:
      mode: soft
      soft:
        rate_full:
        - 1.3250014509195691e-05
        - 6.787023365766736e-06
        rate_zero:
        - 0.0006434554218928477
        - 0.0015940693318161443
        error_full:
        - 0.00027627340335156407
        - 0.001295481837181304
        error_zero:
        - 0.02711704273702131
        - 0.002542088874308515
    scaling:
      error:
      - 0.015357337218593245
      - 0.006988810470458666
      error_rate:
      - 1.1437954895820908
      - 0.40267377364185136
      output:
      - 108.50920901544255
      - 5.852988730565304
      error_integral:
      - 0.00018205378509458594
      - 0.00900678413566418
