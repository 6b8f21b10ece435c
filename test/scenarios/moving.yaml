# A moving obstacle for the system tests: "drifter" starts just below the straight line
# from start to goal, so the first plan bends around it, and drifts down and away at
# 0.15 m/s: the planner sees it move (world/obstacles) and replans, each path straighter.
name: moving
field:
  size: [8.0, 4.0]
start: [1.0, 2.0]
goal: [7.0, 2.0]
altitude: 1.0
obstacles:
  - name: drifter
    circle: {center: [4.0, 1.4], radius: 0.3}
    velocity: [0.0, -0.15]
    repulsive_gain: 1.0
  - name: post
    circle: {center: [5.5, 3.2], radius: 0.3}
    repulsive_gain: 1.0
