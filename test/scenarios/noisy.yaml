# The small flight (small.yaml) on a sensor's odometry, beyond the paper: a light steady
# wind on the drag (the paper's PD keeps an offset in a stronger one), and odometry that is
# noisy, 20 ms late (one period of the mission's 50 Hz) and loses one measurement in twenty. quad/odom is what the controller sees; quad/odom_truth and
# world/wind are beside it in the bag.
name: noisy
field:
  size: [6.0, 4.0]
start: [1.0, 1.0]
goal: [5.0, 3.0]
altitude: 1.0
obstacles:
  - name: post
    circle: {center: [2.6, 2.9], radius: 0.3}
    repulsive_gain: 1.0
aerodynamics: true
wind: {velocity: [0.3, 0.1, 0.0]}
odometry: {position_noise: 0.01, velocity_noise: 0.02, attitude_noise: 0.005, rate_noise: 0.01, delay: 0.02, rate: 50, drop: 0.05, seed: 7}
