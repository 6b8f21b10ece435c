"""What a quadrotor mission can mean: the bounds on every magnitude a scenario file, a
vehicle file or a node parameter may give, each defined once (docs/scenarios.md, 'Limits').

Each bound is far beyond a real mission and far below where the planner's and the
simulator's float math overflows or the machine runs out of memory; the loaders
(:mod:`apf_world.scenario`, :mod:`quad_model.vehicle`) and the nodes' parameter tables
use these names, so a value refused in one place is refused in all.
"""

from __future__ import annotations

# Lengths (m).
MAX_FIELD_SIDE = 10_000.0  # a field side, an altitude, any planner length
MIN_FIELD_SIDE = 0.1  # a field side: narrower holds no vehicle
MIN_LENGTH = 1e-4  # the finest step, spacing, tolerance, grid or influence distance
# An obstacle's centre or vertex: within this of the field (farther it cannot act).
MAX_OUTSIDE = MAX_FIELD_SIDE
MAX_ROBOT_RADIUS = 10.0  # the robot's radius for planning (the planner node's too)
MAX_VEHICLE_RADIUS = 5.0  # the simulator's and the controller's collision sphere

# Speeds (m/s).
MAX_VEHICLE_SPEED = 20.0  # the trajectory's speed limit (and the planner's prediction)
MAX_OBSTACLE_SPEED = 100.0  # a moving obstacle: five times the fastest vehicle
MAX_WIND_SPEED = 30.0  # a steady wind (component and norm): a storm no quadrotor flies in
MAX_SEED = 2**32 - 1  # a random seed: numpy takes any, a ROS integer parameter is int64

# A 2D LiDAR (apf_world.lidar): its beams, range (m), rate (Hz), noise (m) and dropout.
MAX_LIDAR_BEAMS = 4096  # a scan's beams: above the densest 2D scanners sold
MAX_LIDAR_RANGE = 100.0  # m: the range of long-range 2D scanners
MIN_LIDAR_RATE, MAX_LIDAR_RATE = 0.1, 100.0  # scans per s
MAX_LIDAR_NOISE = 1.0  # m: a return's standard deviation
MAX_LIDAR_DROPOUT = 0.99  # the share of beams dropped: at least one in a hundred returns

# The odometry sensor's noise (one sigma, per axis) and timing: far beyond any real
# odometry, still a vehicle that can fly on it (docs/simulator.md, 'Odometry as a sensor').
MAX_POSITION_NOISE = 1.0  # m
MAX_VELOCITY_NOISE = 5.0  # m/s
MAX_ATTITUDE_NOISE = 0.5  # rad
MAX_RATE_NOISE = 5.0  # rad/s
MAX_ODOMETRY_DELAY = 1.0  # s
MAX_ODOMETRY_RATE = 1000.0  # Hz, the simulator's highest odometry rate

# Gains of the field (dimensionless in the paper): 20 x the paper's largest RFC (5). With
# the surface distance floored at 1 um, a boundary point's force is at most 1e18 x this,
# and 2e6 points sum to well below the float limit (1.8e308).
MAX_GAIN = 100.0

# Counts.
MAX_OBSTACLES = 5_000
MAX_VERTICES = 1_000  # per polygon
MAX_ITERATIONS = 1_000_000  # path steps
MAX_BOUNDARY_POINTS = 2_000_000  # equidistant points on the walls and obstacles
MAX_VEHICLES = 64  # a fleet's vehicles (each runs three nodes)

# Memory budgets of the planner's arrays, in cells or points (each about 8 bytes per
# array): what it computes from its inputs and refuses (or coarsens) before allocating.
MAX_GRID_CELLS = 1_000_000  # one navigation function grid (about 270 B a cell in all)
MAX_EVALUATION_CELLS = 4_000_000  # query points x boundary points in one array

# Names.
MAX_NAME = 200  # characters of an obstacle's name
MAX_SCENARIO_NAME = 64  # characters of the scenario's name (part of the bag's file name)
MAX_VEHICLE_NAME = 64  # characters of a fleet vehicle's name (its namespace)

# A vehicle file's values (quad_model.vehicle): (least, most, unit), the moments of
# inertia and the rotor coordinates each. From a 10 g micro quadrotor to a 1 t lifter;
# gravity from a small moon to 10 g; a motor lag from 0.1 s (the attitude loop's default
# poles need motor_gain > 8.4 1/s) to 1 ms. The simulator also needs motor_gain x
# physics_step <= MAX_MOTOR_STEP for its RK4 to stay stable.
VEHICLE_LIMITS: dict[str, tuple[float, float, str]] = {
    'mass': (0.01, 1000.0, 'kg'),
    'gravity': (0.1, 100.0, 'm/s^2'),
    'arm_length': (0.01, 4.0, 'm'),
    'inertia': (1e-6, 1e4, 'kg m^2'),
    'thrust_coefficient': (1e-10, 1.0, 'N/(rad/s)^2'),
    'moment_coefficient': (1e-12, 1.0, 'N m/(rad/s)^2'),
    'motor_gain': (10.0, 1000.0, '1/s'),
    'rotor_speed_min': (0.0, 1e5, 'rad/s'),
    'rotor_speed_max': (1.0, 1e5, 'rad/s'),
    'rotor_positions': (-4.0, 4.0, 'm'),
}
MAX_MOTOR_STEP = 2.0  # motor_gain x physics_step (RK4 is stable below 2.78)
