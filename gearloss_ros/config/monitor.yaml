# Parameters of the gearloss_monitor node (gearloss_ros/monitor_node.py), with their defaults
# (tests/test_monitor_params.py checks them against the node). Use:
#   .venv/bin/gearloss-monitor --ros-args --params-file gearloss_ros/config/monitor.yaml
# "/**" matches the node under any namespace and node name (e.g. -r __ns:=/tcu).
/**:
  ros__parameters:
    # read-only (restart to change)
    transmission_file: ""          # TOML transmission data; "" = bundled 8-speed (ZF 8HP70 layout)
    loss_model: "ehl"              # gearloss_core registry name: ehl, none, ...
    loss_allocation: "carrier"     # mesh loss torques: "carrier" (carrier-frame couple) or "paper" (Eq. 11a)
    scope: "total"                 # "total" (with clutch drag, bearing no-load, seals) or "load-dependent" (the paper's)
    max_iterations: 50             # power-flow iterations per solve
    evaluator: "table"             # "table": cached loss table (exact solver outside its domain); "exact": solver only
    hardware_id: ""                # /diagnostics hardware_id; "" = transmission file name (zf8hp70)
    input_shaft_type: "sensor_msgs/msg/JointState"  # or std_msgs/msg/Float64 (input_speed + input_torque)
    gear_type: "gearloss_msgs/msg/GearState"        # or std_msgs/msg/Int8, std_msgs/msg/UInt8
    oil_temperature_type: "sensor_msgs/msg/Temperature"  # or std_msgs/msg/Float64 (degC)
    calibration_file: ""           # `gearloss calibrate --out` TOML: its model + parameters replace loss_model
    output_joint_name: "output_shaft"  # measured output shaft in the JointState: health residual
    health_torque_uncertainty_pct: 1.0  # 1-sigma of each torque sensor, % of reading
    health_torque_floor_nm: 0.8    # absolute part of it, N*m
    health_speed_uncertainty_pct: 0.2
    health_model_uncertainty_pct: 5.0
    health_allowance: 0.1          # CUSUM allowance k, sigma per sample
    health_warn_threshold: 100.0   # CUSUM WARN level, sigma
    health_error_threshold: 300.0  # CUSUM ERROR level, sigma
    health_smoothing_time_s: 5.0   # smoothed relative residual time constant, s
    health_min_speed: 5.0          # rad/s; slower samples are not used (speed pick-up threshold)
    # changeable at run time
    joint_name: "input_shaft"      # joint of sensor_msgs/JointState on input_shaft
    torque_timeout_s: 0.1          # Float64 input_torque older than its speed sample by more: stale
    gear_timeout_s: 0.5            # gear older than this (node clock - header stamp): losses invalid
    temperature_timeout_s: 5.0     # oil temperature older than this: stale
    default_oil_temperature_c: 90.0
    use_default_oil_temperature: false  # true: stale/missing temperature -> default, flagged in status + diagnostics
    min_input_speed: 0.0           # rad/s; negative input speeds are refused
    # The operating limits default to the transmission file's [limits] and the lubricant model's
    # valid temperature domain, and cannot be set beyond them (declared ranges). To narrow them:
    # max_input_speed: 600.0       # rad/s
    # max_input_torque: 500.0      # N*m, drive and coast (|T|)
    # min_oil_temperature_c: -20.0
    # max_oil_temperature_c: 130.0
    max_map_points: 2000           # compute_loss_map limit, points over all requested gears (ceiling 20000)
    max_pending_map_requests: 2    # map requests accepted at once; more get success=false "busy" (ceiling 8)
    diagnostics_period_s: 1.0      # /diagnostics report period, s (steady clock)
