"""The overhead camera simulated: synthetic scenes of floor markers and driving robots, rendered
live or written to disk with truth and odometry."""
