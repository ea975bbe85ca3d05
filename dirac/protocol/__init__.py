"""The protocol's roles (sans-I/O) and the wire forms of their state."""
