# Sixteen vehicles in sixteen lanes 1.5 m apart, each flying 8 m along its lane, every
# other one the other way: the fleet that mission.launch.py and apf_mission fly at scale
# (docs/mission.md, 'A fleet's cost'; src/apf_mission/test/test_fleet_mission.py).
name: fleet_lanes16
field:
  size: [12.0, 25.0]
altitude: 1.0
vehicles:
  - {name: uav1, start: [2.0, 1.25], goal: [10.0, 1.25]}
  - {name: uav2, start: [10.0, 2.75], goal: [2.0, 2.75]}
  - {name: uav3, start: [2.0, 4.25], goal: [10.0, 4.25]}
  - {name: uav4, start: [10.0, 5.75], goal: [2.0, 5.75]}
  - {name: uav5, start: [2.0, 7.25], goal: [10.0, 7.25]}
  - {name: uav6, start: [10.0, 8.75], goal: [2.0, 8.75]}
  - {name: uav7, start: [2.0, 10.25], goal: [10.0, 10.25]}
  - {name: uav8, start: [10.0, 11.75], goal: [2.0, 11.75]}
  - {name: uav9, start: [2.0, 13.25], goal: [10.0, 13.25]}
  - {name: uav10, start: [10.0, 14.75], goal: [2.0, 14.75]}
  - {name: uav11, start: [2.0, 16.25], goal: [10.0, 16.25]}
  - {name: uav12, start: [10.0, 17.75], goal: [2.0, 17.75]}
  - {name: uav13, start: [2.0, 19.25], goal: [10.0, 19.25]}
  - {name: uav14, start: [10.0, 20.75], goal: [2.0, 20.75]}
  - {name: uav15, start: [2.0, 22.25], goal: [10.0, 22.25]}
  - {name: uav16, start: [10.0, 23.75], goal: [2.0, 23.75]}
planner:
  vehicle_margin: 0.0484  # the robot: the vehicle's sphere + a tracking margin (0.37 m)
