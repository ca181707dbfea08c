"""The simulated SCARA: the plant, the sim node, lock-step."""
