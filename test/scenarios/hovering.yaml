# The vehicle hovers at its goal (0.2 m from its start) while an obstacle drives at it at
# 0.5 m/s from the north (test/test_system_moving.py): it passes, bounces off the south
# wall, passes again and goes on to the north wall. The field is 10 m tall so that the
# charger is then away for about 25 s: in a 6 m field it came back every 10.6 s, and
# whether the vehicle got its 3 s hold between two passes was chance (a small change to
# the trajectory design flipped it).
name: hovering
field:
  size: [8.0, 10.0]
start: [3.8, 3.0]
goal: [4.0, 3.0]
altitude: 1.0
obstacles:
  - name: charger
    circle: {center: [4.0, 5.3], radius: 0.35}
    velocity: [0.0, -0.5]
