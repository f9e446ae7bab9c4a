"""Code that runs on robots: the EV3 client, the simulated robot and the microcontroller client."""
