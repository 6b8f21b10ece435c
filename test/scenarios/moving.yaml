# A moving obstacle for the system tests: "drifter" starts below the straight line from
# start to goal and drifts up into it at 0.12 m/s, so the first plan (a straight line)
# would pass it at a few centimetres; the planner must see it move and replan around it.
name: moving
field:
  size: [8.0, 4.0]
start: [1.0, 2.0]
goal: [7.0, 2.0]
altitude: 1.0
obstacles:
  - name: drifter
    circle: {center: [5.0, 0.8], radius: 0.3}
    velocity: [0.0, 0.12]
    repulsive_gain: 1.0
  - name: post
    circle: {center: [3.0, 3.2], radius: 0.3}
    repulsive_gain: 1.0
