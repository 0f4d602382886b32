# Error-state Kalman filter (uwb_eskf): one parameter set for the UTIL flights and the robot.
# Read by `replay --params` and (later) the eskf_node; units are in the names.
# Anchor pairs are flat lists [a0, b0, a1, b1, ...] (ROS parameters hold no lists of lists).
eskf_node:
  ros__parameters:
    lever_arm_m: [-0.01245, 0.00127, 0.0908]   # IMU -> UWB antenna, body frame (Crazyflie + LPS deck)
    # IMU noise densities; larger than a datasheet's because they also absorb the
    # vibration of a flying Crazyflie and the unmodelled lag of the TDOA data.
    accel_noise_density: 0.5          # m/s^2/sqrt(Hz)
    gyro_noise_density: 0.005         # rad/s/sqrt(Hz)
    accel_bias_random_walk: 0.01      # m/s^3/sqrt(Hz)
    gyro_bias_random_walk: 0.0005     # rad/s^2/sqrt(Hz)
    # Real TDOA errors are ~0.15 m with per-pair biases of up to 0.2 m: 0.25 m keeps the
    # filter from trusting them more than they deserve.
    tdoa_std_m: 0.25
    # Nominal pairs (nominal_pairs / outside_nominal_variance_m2) are left unset: 0.25² m²
    # already exceeds the 0.025 m² the reference system gave out-of-sequence TDoA2 pairs.
    # Mahalanobis distance |r|/sqrt(S); a TDOA with r^2/S > threshold^2 is rejected.
    tdoa_rejection_threshold: 4.0
    tdoa_max_lag_s: 0.05
    covariance_period_s: 0.005        # 200 Hz covariance propagation; the nominal state follows every IMU sample
    imu_gap_s: 0.01
    imu_max_gap_s: 0.5
    initial_yaw_rad: 0.0
    initial_yaw_std_rad: 0.2
    # Zero-velocity updates while at rest: limits no block of a flying Crazyflie meets.
    zero_velocity_updates: true
    rest_max_gyro_rad_s: 0.04
    rest_max_accel_deviation_m_s2: 0.1
    zero_velocity_std_m_s: 0.02
    rest_max_speed_m_s: 0.3           # the IMU alone cannot tell rest from smooth constant velocity
    fix_window_s: 0.3
    fix_inlier_threshold_m: 0.3
    fix_min_inlier_fraction: 0.8
    fix_min_pairs: 6
    workspace_margin_m: 0.5
    lockout_window: 40
    lockout_rejection_fraction: 0.6
    lockout_median_nis: 3.0
    recovery_std_m: 1.0                 # widen position/velocity std to this when no fix passes
