"""Simulated arena for the demo and tests: synthetic cameras and robot physics."""
