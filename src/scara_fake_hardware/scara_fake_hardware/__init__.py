"""Fake hardware: the emulators of the I/O board and of two CiA 402 drives (two executables)."""
