"""vsfuzzy_experiments."""
