"""Arena client for Lego EV3 robots: CPython 3.5+ on ev3dev or Pybricks MicroPython."""
