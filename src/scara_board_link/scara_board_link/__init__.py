"""The bus to the I/O board: protocol v3 (pure), transports, the link thread, a bridge backend."""
