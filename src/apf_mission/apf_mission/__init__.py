"""Mission runner, MCAP recorder, bag analysis and replay."""
