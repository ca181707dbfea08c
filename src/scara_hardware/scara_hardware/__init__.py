"""The SCARA's hardware interface: the hardware bridge, the drive rules, the backend interface."""
