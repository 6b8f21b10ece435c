"""The model of the world shared by every package: scenarios, obstacles, walls, markers."""
