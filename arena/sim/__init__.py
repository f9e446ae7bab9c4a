"""The simulated arena for the demo, tests and benchmarks, one sub-package per thing simulated:
the overhead camera, the robots' phone cameras, the IP Webcam app, robot motion, the players and
the demo that puts them together."""
