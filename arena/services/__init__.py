"""Cleanup contexts that wire the I/O layers (vision, tracking, robots) to the bus for app.py."""
