"""APF global path planner (paper sections II and IV)."""
