"""Robot motion simulated: scripted drives, path following with noise and slip, the benchmark's
paths."""
