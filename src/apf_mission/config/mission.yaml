# The parameters of the mission's nodes as one ROS 2 parameter file: what apf_mission and
# mission.launch.py give them (apf_mission.mission_commands.node_commands; a test keeps the two the
# same), for flying the mission by hand with `ros2 run` (docs/mission.md):
#   ros2 run quad_sim quad_sim_node --ros-args --params-file mission.yaml
# Give it to every node. The keys are `/**/<node>` so they apply in any namespace
# (`-r __ns:=/uav1`); `/**` applies to all. They are node-specific, so they win over
# `-p name:=value` on the same command line: to change one, edit a copy of this file, or
# give a second file after it. An empty scenario_file is the embedded paper scenario:
# give the planner, the simulator, the controller and the monitor the same file.
/**:
  ros__parameters:
    use_sim_time: true        # every node on /clock from the simulator

/**/quad_sim:
  ros__parameters:
    use_sim_time: false       # the clock source itself (its timers use the steady clock)
    scenario_file: ''
    lockstep: true            # advance a control period only when its command arrived
    replan_sync: true         # and past a replan check's time only with the planner's answer
    lockstep_timeout: 5.0     # wall s before holding the last command
    real_time_factor: 0.0     # as fast as the machine allows; 1.0 to watch it live
    odom_rate: 50.0           # the lockstep period: one command per odometry message
    rotor_speeds_rate: 10.0   # only the bag takes them (docs/mission.md, 'A fleet's cost')
    # Sim time holds at 0 until each of these nodes subscribes to the topic (node:topic):
    # then the recorder, the controller, the planner and the monitor see the flight from
    # t = 0, whatever order they were started in.
    start_gate: >-
      quad_controller:quad/odom quad_controller:plan quad_controller:planner/sync
      apf_planner:quad/odom apf_planner:world/obstacles
      mission_monitor:quad/odom mission_monitor:quad/status
      apf_recorder:quad/odom apf_recorder:/clock apf_recorder:quad/rotor_speeds
      apf_recorder:quad/rotor_speed_cmd apf_recorder:quad/reference
      apf_recorder:quad/trajectory apf_recorder:plan apf_recorder:quad/status
      apf_recorder:world/obstacles apf_recorder:planner/events apf_recorder:mission/status
      apf_recorder:planner/sync
    start_gate_timeout: 30.0  # wall s; then it names what is missing and starts anyway

/**/apf_planner:
  ros__parameters:
    scenario_file: ''
    replan_sync: true         # replan checks at fixed sim times, answered on planner/sync

/**/quad_controller:
  ros__parameters:
    control_rate: 50.0        # equal to the simulator's odom_rate in lockstep
    reference_rate: 10.0      # quad/reference: only the bag takes it
    replan_sync: true         # switch to a plan exactly at its stamp, awaiting the planner
    scenario_file: ''         # plans must keep clear of its field and static obstacles

/**/mission_monitor:
  ros__parameters:
    use_sim_time: false       # its sim time is the odometry's stamps; its timers are steady
    scenario_file: ''
    goal_tolerance: 0.25      # m: reached within this of the goal,
    hold_speed: 0.1           # m/s: slower than this,
    hold_time: 1.0            # s: for this long
    sim_time_limit: 120.0     # s of sim time, then timed out
    wall_time_limit: 900.0    # s of wall time, then timed out
    exit_on_verdict: true     # the monitor exits at the verdict (0 reached, 1 not, 3 failed)
