"""The link to the I/O board: protocol (pure), transports, counter conversions."""
