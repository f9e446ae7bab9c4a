"""Arena client for Lego EV3 robots on ev3dev (Python 3.5, standard library only)."""
