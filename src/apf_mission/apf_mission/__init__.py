"""The mission runner: every node and the recorder together, flown to the goal."""
