"""The Android "IP Webcam" app simulated: its HTTP protocol, settings and one shared capture."""
