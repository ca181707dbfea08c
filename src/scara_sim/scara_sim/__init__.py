"""scara_sim."""
