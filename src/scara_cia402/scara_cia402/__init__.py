"""CiA 402 servo drives over CANopen: the profile (pure), the bridge's master, the emulator."""
