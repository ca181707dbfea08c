"""Bring-up (the launch role): a scenario's nodes as processes, over DDS or on hardware."""
