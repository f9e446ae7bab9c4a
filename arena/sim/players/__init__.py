"""Players simulated: bots that play a robot through the same `/game` input a browser sends."""
