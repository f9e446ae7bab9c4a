"""Path missions and the drawing robot: goal paths from files, runs that follow them server-side."""
