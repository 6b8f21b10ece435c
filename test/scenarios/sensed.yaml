# Flown on the LiDAR's scans for the system tests: told nothing of the obstacles, the
# vehicle's first plan runs straight through the block; the first scan shows it blocked
# and the planner replans around it on the map it builds.
name: sensed
field:
  size: [8.0, 4.0]
start: [1.0, 2.0]
goal: [7.0, 2.0]
altitude: 1.0
obstacles:
  - name: block
    polygon: [[3.6, 1.2], [4.2, 1.2], [4.2, 2.8], [3.6, 2.8]]
planner:
  robot_radius: 0.37
sensing:
  mode: lidar
  beams: 180
  range: 6.0
  rate: 10.0
  noise: 0.01
  seed: 5
