# A short flight for the system tests: 4.5 m diagonal past one obstacle that the path
# clears by more than the vehicle's size, in a 6 x 4 m field.
name: small
field:
  size: [6.0, 4.0]
start: [1.0, 1.0]
goal: [5.0, 3.0]
altitude: 1.0
obstacles:
  - name: post
    circle: {center: [2.6, 2.9], radius: 0.3}
    repulsive_gain: 1.0
