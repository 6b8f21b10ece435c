# The antipodal ring swap (RVO2's Circle example): 16 vehicles evenly on a circle of radius
# 8 m about the centre of a 20 x 20 m field, each flying to the opposite point through the
# centre. Written by bench/bench_swarm.py's ring(16) (the bench flies the same fleet through
# the cores and ORCA); `apf_mission test/scenarios/fleet_ring16.yaml` flies it through the nodes.
name: fleet_ring16
field:
  size: [20.0, 20.0]
altitude: 1.0
vehicles:
  - {name: uav1, start: [18.0, 10.0], goal: [2.0, 10.0]}
  - {name: uav2, start: [17.391, 13.0615], goal: [2.609, 6.9385]}
  - {name: uav3, start: [15.6569, 15.6569], goal: [4.3431, 4.3431]}
  - {name: uav4, start: [13.0615, 17.391], goal: [6.9385, 2.609]}
  - {name: uav5, start: [10.0, 18.0], goal: [10.0, 2.0]}
  - {name: uav6, start: [6.9385, 17.391], goal: [13.0615, 2.609]}
  - {name: uav7, start: [4.3431, 15.6569], goal: [15.6569, 4.3431]}
  - {name: uav8, start: [2.609, 13.0615], goal: [17.391, 6.9385]}
  - {name: uav9, start: [2.0, 10.0], goal: [18.0, 10.0]}
  - {name: uav10, start: [2.609, 6.9385], goal: [17.391, 13.0615]}
  - {name: uav11, start: [4.3431, 4.3431], goal: [15.6569, 15.6569]}
  - {name: uav12, start: [6.9385, 2.609], goal: [13.0615, 17.391]}
  - {name: uav13, start: [10.0, 2.0], goal: [10.0, 18.0]}
  - {name: uav14, start: [13.0615, 2.609], goal: [6.9385, 17.391]}
  - {name: uav15, start: [15.6569, 4.3431], goal: [4.3431, 15.6569]}
  - {name: uav16, start: [17.391, 6.9385], goal: [2.609, 13.0615]}
planner:
  vehicle_margin: 0.0484  # the robot: the vehicle's sphere + a tracking margin (0.37 m)
