"""path_planner."""
