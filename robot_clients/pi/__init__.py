"""Arena client for a Raspberry Pi drawing robot: two continuous-rotation servos and a pen servo."""
