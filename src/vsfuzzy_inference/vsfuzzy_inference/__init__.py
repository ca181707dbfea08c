"""The fuzzy inference engine of the paper and its look-up tables (pure: no ROS)."""
