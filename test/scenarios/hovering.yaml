# The vehicle hovers at its goal (0.2 m from its start) while an obstacle drives at it at
# 0.5 m/s from the north wall (test/test_system_moving.py).
name: hovering
field:
  size: [8.0, 6.0]
start: [3.8, 3.0]
goal: [4.0, 3.0]
altitude: 1.0
obstacles:
  - name: charger
    circle: {center: [4.0, 5.3], radius: 0.35}
    velocity: [0.0, -0.5]
