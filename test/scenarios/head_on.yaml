# An obstacle drives along the vehicle's line towards it at 0.3 m/s
# (test/test_system_moving.py).
name: head_on
field:
  size: [12.0, 6.0]
start: [1.0, 3.0]
goal: [11.0, 3.0]
altitude: 1.0
obstacles:
  - name: oncoming
    circle: {center: [9.0, 3.0], radius: 0.35}
    velocity: [-0.3, 0.0]
