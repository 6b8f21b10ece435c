# The parameters apf_mission gives the nodes, as one ROS 2 parameter file: the ROS-native
# way to fly the mission by hand (docs/mission.md). Give it to every node:
#   ros2 run quad_sim quad_sim_node --ros-args --params-file mission.yaml
# Each node reads its own section; `/**` applies to all. An empty scenario_file is the
# embedded paper scenario: give planner and simulator the same file.
/**:
  ros__parameters:
    use_sim_time: true        # every node on /clock from the simulator

quad_sim:
  ros__parameters:
    use_sim_time: false       # the clock source itself (its timers use the steady clock)
    scenario_file: ''
    lockstep: true            # advance a control period only when its command arrived
    lockstep_timeout: 5.0     # wall s before holding the last command
    real_time_factor: 0.0     # as fast as the machine allows; 1.0 to watch it live
    odom_rate: 50.0           # the lockstep period: one command per odometry message

apf_planner:
  ros__parameters:
    scenario_file: ''
    method: verlet

quad_controller:
  ros__parameters:
    control_rate: 50.0        # equal to the simulator's odom_rate in lockstep
    max_speed: 1.0
    max_acceleration: 1.0
