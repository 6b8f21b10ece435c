# The paper's Table II vehicle in SI units: the defaults of quad_model.vehicle.VehicleParams.
# Use as `-p vehicle_file:=...` (quad_sim_node, quad_controller_node) or `--params` of
# quad_sim_openloop; every key is optional.
mass: 1.08                          # m, kg
gravity: 9.8                        # g, m/s^2
arm_length: 0.22                    # L, rotor axis to centre, m
inertia: [0.0128, 0.0128, 0.0230]   # Ixx, Iyy, Izz, kg m^2 (not in the paper: docs/simulator.md)
thrust_coefficient: 5.572e-6        # kF, N/(rad/s)^2 (Table II: 6.11e-8 N/rpm^2)
moment_coefficient: 1.368e-7        # kM, N m/(rad/s)^2 (Table II: 1.5e-9 N m/rpm^2)
motor_gain: 20.0                    # km, 1/s: dw/dt = km (w_cmd - w)
rotor_speed_min: 0.0                # rad/s
rotor_speed_max: 1500.0             # rad/s (not in the paper; hover is 689 rad/s)
# Rotor geometry ('+' layout at arm_length when rotor_positions is absent):
# rotor_positions: [[0.22, 0.0], [0.0, 0.22], [-0.22, 0.0], [0.0, -0.22]]   # [x, y] in base_link, m
rotor_directions: [1, -1, 1, -1]    # sign of each rotor's drag moment about +z (M_z = kM sum d w^2)
