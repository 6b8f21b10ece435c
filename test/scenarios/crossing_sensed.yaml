# crossing.yaml on a sensor's odometry, beyond the paper: replans every 0.5 s around the
# crosser while the odometry is noisy, 20 ms late and loses one measurement in ten
# (test/test_system_sensed.py flies it twice: the same flight to the bit; with this seed
# no run of lost measurements leaves the controller without odometry for its timeout).
name: crossing_sensed
field:
  size: [10.0, 6.0]
start: [1.0, 3.0]
goal: [9.0, 3.0]
altitude: 1.0
obstacles:
  - name: crosser
    circle: {center: [5.0, 0.8], radius: 0.35}
    velocity: [0.0, 0.4]
odometry: {position_noise: 0.01, delay: 0.02, drop: 0.1, seed: 3}
