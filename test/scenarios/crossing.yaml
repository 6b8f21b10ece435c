# An obstacle sweeps across the straight line from start to goal at 0.4 m/s, timed to
# meet the vehicle there (test/test_system_moving.py).
name: crossing
field:
  size: [10.0, 6.0]
start: [1.0, 3.0]
goal: [9.0, 3.0]
altitude: 1.0
obstacles:
  - name: crosser
    circle: {center: [5.0, 0.8], radius: 0.35}
    velocity: [0.0, 0.4]
