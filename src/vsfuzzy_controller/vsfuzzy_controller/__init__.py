"""vsfuzzy_controller."""
