# The flight across the TurtleBot3 world (turtlebot3_world.yaml) flown knowing nothing of
# the map: the vehicle is told the field (the map's extent) and flies on its LiDAR's
# scans, building the map as it goes (docs/planner.md, 'Flying on the scans').
name: turtlebot3_world_sensed
map: maps/turtlebot3_world.yaml
start: [-2.0, -0.5]
goal: [1.9, 0.6]
altitude: 1.0
planner:
  robot_radius: 0.35
sensing:
  mode: lidar
  beams: 180
  range: 8.0
  rate: 10.0
  noise: 0.01
  dropout: 0.02
  seed: 3
