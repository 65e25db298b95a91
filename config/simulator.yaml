# ROS parameters of the simulator node (vocaltract_ros/simulator):
#   simulator --ros-args --params-file config/simulator.yaml
# Floating-point parameters must be written with a decimal point (200.0, not 200).
simulator:
  ros__parameters:
    # Integrator step [s] (read-only): must equal integrator.dt_s of config/model.yaml.
    dt_s: 0.001
    # Simulation seconds per wall second: 1.0 = real time, 0.5 = half speed,
    # 0.0 = as fast as possible. May be changed at runtime.
    real_time_factor: 1.0
    # Rate of /clock, articulator_state, mesh_state and muscle_state in simulation time
    # [Hz] (read-only); the period must be a whole number of steps (200 Hz = 5 steps).
    publish_rate_hz: 200.0
    # Rate of markers in simulation time [Hz] (read-only); the period must be a whole
    # number of publish periods.
    marker_rate_hz: 20.0
    # lambda = rest lengths + this [m] until the first `lambda` message and after a reset.
    initial_lambda_offset_m: -0.002
    # State at start and after ~/reset: rest.
    start_configuration: rest
