"""CiA 402 servo drives over CANopen: the profile (pure), the bus description, the master."""
