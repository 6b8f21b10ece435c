"""Flight metrics and plots from a recorded bag."""
