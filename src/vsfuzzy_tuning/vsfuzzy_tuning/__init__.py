"""The fair tuner of the vsfuzzy laws, its report, and the comparison of the tuned laws."""
