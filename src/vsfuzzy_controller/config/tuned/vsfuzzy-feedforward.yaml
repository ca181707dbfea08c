# Tuned vsfuzzy controller: scripts/tune --law vsfuzzy --feedforward model --trials 300 --jobs 2 --warm-start fuzzy_pd
# seed 1, 300 trials, sampler tpe, trial 1, objective 8.73815 (sum of ISE / resolver floor + hold counts beyond 1)
# budget: torque-rate RMS of tau - tau_path <= [5.0, 1.0] N m (run and hold), <= 5 PD <-> PID per s of hold, saturation <= 1% of samples; robust over friction x[1.0, 0.7, 1.3]
# with the model's feedforward: set feedforward.payload to the payload in the arm (the model's named payloads; tuned with each scenario's own)
/**:
  ros__parameters:
    controller: vsfuzzy
    feedforward:
      coulomb_band: 0.05
      mode: model
    switching:
      mode: never
      threshold:
      - 3.0e-05
      - 3.0e-05
      max_steady_state_error:
      - 0.01
      - 0.005
    scaling:
      error:
      - 0.003028310215692265
      - 0.00793041504708332
      error_rate:
      - 0.6865056747738439
      - 0.35062033316577196
      output:
      - 64.3543149430553
      - 5.185436580307306
      error_integral:
      - 0.0003
      - 0.0008
