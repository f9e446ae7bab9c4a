"""Path missions for several robots and the drawing robot."""
