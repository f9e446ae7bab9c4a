"""Recordings: what the arena publishes, written to MCAP files off the event loop, and read back."""
