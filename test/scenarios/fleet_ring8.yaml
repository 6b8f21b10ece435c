# The antipodal ring swap (RVO2's Circle example): 8 vehicles evenly on a circle of radius
# 8 m about the centre of a 20 x 20 m field, each flying to the opposite point through the
# centre. Written by bench/bench_swarm.py's ring(8) (the bench flies the same fleet through
# the cores and ORCA); `apf_mission test/scenarios/fleet_ring8.yaml` flies it through the nodes.
name: fleet_ring8
field:
  size: [20.0, 20.0]
altitude: 1.0
vehicles:
  - {name: uav1, start: [18.0, 10.0], goal: [2.0, 10.0]}
  - {name: uav2, start: [15.6569, 15.6569], goal: [4.3431, 4.3431]}
  - {name: uav3, start: [10.0, 18.0], goal: [10.0, 2.0]}
  - {name: uav4, start: [4.3431, 15.6569], goal: [15.6569, 4.3431]}
  - {name: uav5, start: [2.0, 10.0], goal: [18.0, 10.0]}
  - {name: uav6, start: [4.3431, 4.3431], goal: [15.6569, 15.6569]}
  - {name: uav7, start: [10.0, 2.0], goal: [10.0, 18.0]}
  - {name: uav8, start: [15.6569, 4.3431], goal: [4.3431, 15.6569]}
planner:
  vehicle_margin: 0.0484  # the robot: the vehicle's sphere + a tracking margin (0.37 m)
