"""Topic names of the graph (docs/interfaces.md, 'Topics'); relative so namespaces apply."""

PLAN = 'plan'  # nav_msgs/Path, frame map, transient local
GOAL_POSE = 'goal_pose'  # geometry_msgs/PoseStamped
PLANNER_MARKERS = 'planner/markers'  # visualization_msgs/MarkerArray
PLANNER_EVENTS = 'planner/events'  # std_msgs/String, one JSON object per local-minimum event
PLANNER_SYNC = 'planner/sync'  # std_msgs/String, JSON: the answer to each replan check
EVASION = 'quad/evasion'  # std_msgs/String, JSON: the controller's evasive actions
ODOM = 'quad/odom'  # nav_msgs/Odometry: pose in odom, twist in base_link; what the sensor gives
ODOM_TRUTH = 'quad/odom_truth'  # nav_msgs/Odometry as quad/odom: the true state (noisy sensor)
WIND = 'world/wind'  # geometry_msgs/Vector3Stamped, frame map: the wind (aerodynamics on)
ROTOR_SPEED_CMD = 'quad/rotor_speed_cmd'  # sensor_msgs/JointState, velocity in rad/s
ROTOR_SPEEDS = 'quad/rotor_speeds'  # sensor_msgs/JointState, actual rotor speeds, rad/s
SIM_STATUS = 'quad/status'  # std_msgs/String, JSON: collision flag and reason
TRAJECTORY = 'quad/trajectory'  # trajectory_msgs/MultiDOFJointTrajectory (RotorS)
REFERENCE = 'quad/reference'  # trajectory_msgs/MultiDOFJointTrajectory, one point: now
WORLD_OBSTACLES = 'world/obstacles'  # visualization_msgs/MarkerArray from the simulator
EVASION = 'quad/evasion'  # std_msgs/String, one JSON object per evasive action's start or end
CLOCK = '/clock'  # rosgraph_msgs/Clock (absolute: the clock is global)
SCAN = 'scan'  # sensor_msgs/LaserScan, frame laser: the simulated LiDAR (sensing: lidar)
PLANNER_MAP = 'planner/map'  # nav_msgs/OccupancyGrid, latched: the map built in flight
MAP = '/map'  # nav_msgs/OccupancyGrid, the world's map (absolute: one world for a fleet)
MISSION_STATUS = 'mission/status'  # diagnostic_msgs/DiagnosticStatus, latched (mission_status)
# tf2's topics (absolute, as tf2_ros has them); published only where tf2_msgs is installed.
TF = '/tf'  # tf2_msgs/TFMessage: odom -> base_link of every vehicle, with each odometry
TF_STATIC = '/tf_static'  # tf2_msgs/TFMessage: map -> odom (the identity) of each, once

ROTOR_NAMES = ('rotor_1', 'rotor_2', 'rotor_3', 'rotor_4')
MAP_FRAME = 'map'  # REP 105's world frame, shared by every vehicle: never prefixed
ODOM_FRAME = 'odom'  # REP 105: the odometry's frame, child of map (identity here)
BODY_FRAME = 'base_link'
LASER_FRAME = 'laser'  # the LiDAR's, under base_link (the identity: at the centre of mass)


def vehicle_frame(namespace: str, frame: str) -> str:
    """A vehicle's own frame (``odom``, ``base_link``) as named among several vehicles:
    under its namespace ('/uav1' -> 'uav1/base_link'), as is at the root. A ``frame`` that
    holds a '/' is a full name already and is kept."""
    prefix = namespace.strip('/')
    return f'{prefix}/{frame}' if prefix and '/' not in frame else frame
