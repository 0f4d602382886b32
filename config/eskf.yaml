# Error-state Kalman filter (uwb_eskf): one parameter set for the UTIL flights and the handheld.
# Read by eskf_node (`ros2 run uwb_eskf eskf_node --ros-args --params-file config/eskf.yaml`)
# and by `replay --params` (which ignores the node's topic, frame and rate settings).
# Units are in the names; every parameter's description and range: the node's parameter
# descriptors (`ros2 param describe /eskf_node <name>`) or uwb_eskf/core/config.py.
# Anchor pairs are flat lists [a0, b0, a1, b1, ...] (ROS parameters hold no lists of lists).
/**/eskf_node:
  ros__parameters:
    # ---- the node ----------------------------------------------------------------------------
    anchors_file: ""                  # empty: the latched `anchors` topic (anchor_publisher); or a path / package://
    publish_rate_hz: 420.0            # odometry + pose, from the IMU callback (at most the IMU rate)
    map_frame: map                    # header.frame_id of the outputs: the anchors' frame
    base_link_frame: base_link        # child_frame_id: the IMU's body frame
    publish_tf: false                 # map -> base_link on /tf (needs tf2_ros: on the Pi, not from PyPI)
    publish_innovations: true         # every TDOA update on `innovations` (uwb_tdoa_msgs/TdoaInnovation)
    imu_accel_unit: m/s^2             # m/s^2 (sensor_msgs, lps_driver_node) or g
    imu_gyro_unit: rad/s              # rad/s (sensor_msgs, lps_driver_node) or deg/s
    expected_imu_rate_hz: 476.0       # the handheld's LSM9DS1 (config/lps_driver.yaml); diagnostics warn below 80%
    expected_tdoa_rate_hz: 100.0      # TDoA3 gives ~200/s, TDoA2 ~400/s; diagnostics warn below 80%
    sensor_timeout: 2.0               # s without an input: reported stale (ERROR) in /diagnostics
    diagnostics_period_s: 1.0
    wait_for_stamp_order: false       # true: odometry waits for the TDOA stream (replay's outputs exactly, for evaluation)
    max_output_lag_s: 0.25            # odometry stamped further behind the wall clock: behind real time, thinned
    behind_output_rate_hz: 10.0       # the newest odometry at this rate while behind; /diagnostics warns
    reset_on_time_jump_back: true     # an IMU time jump back (looped bag, reset clock) restarts the whole estimator

    # ---- the estimator -----------------------------------------------------------------------
    # One set for every shipped UTIL flight of both days, chosen by benchmarks/eskf_tuning.py
    # (grid over the rectification states and the TDOA error model, leave-one-day-out checked);
    # the reasons for each mechanism are in the README.
    lever_arm_m: [-0.01245, 0.00127, 0.0908]   # IMU -> UWB antenna, body frame (Crazyflie + LPS deck)
    # IMU noise densities. The accelerometer's covers a flying Crazyflie's vibration (its
    # datasheet density is ~0.002 m/s^2/sqrt(Hz)); larger values let the ground's TDOA after
    # landing drag the estimate away.
    accel_noise_density: 0.06         # m/s^2/sqrt(Hz)
    gyro_noise_density: 0.005         # rad/s/sqrt(Hz)
    accel_bias_random_walk: 0.01      # m/s^3/sqrt(Hz)
    # In flight a MEMS accelerometer's offset moves with the vibration (rectification): against
    # the truth, per 0.5 s, the UTIL Crazyflies' x and y offsets follow the vibration std s
    # measured on the same block (R^2 0.8-0.95 on 2021-04-25, where they reach -6 m/s^2 within a
    # second; slope -0.9 to -1.4 that day, -0.4 to -0.6 in x on 2021-04-26), z not at all. The
    # offset read is b_a + k * s per body axis, k a state per axis learnt in flight (the figures
    # barely change for a prior std of 0.5 to 2); 0 removes the three states.
    accel_rectification_std: 0.5
    accel_rectification_random_walk: 0.0   # 1/sqrt(s): k is the airframe's; a walk of 0.02 cost 0425 0.015 m
    # The offset without vibration. The 0.1-0.2 g a 2021-04-25 Crazyflie reads before take-off is
    # the rectification of its idling motors' vibration (k * s); 0.2 m/s^2 is the BMI088's
    # +-20 mg, the handheld's LSM9DS1 (+-90 mg) at 4.5 std (0.5: 0.001-0.004 m more RMSE per day).
    initial_accel_bias_std_m_s2: 0.2
    gyro_bias_random_walk: 0.0005     # rad/s^2/sqrt(Hz)
    # TDOA error model: white noise plus one NLOS range bias per anchor (a Gauss-Markov
    # state each; a TDOA carries beta_b - beta_a). On the UTIL flights per-anchor biases
    # fitted per 0.5 s explain the residuals from 0.30 m down to 0.17 m RMS.
    tdoa_std_m: 0.06
    anchor_bias_std_m: 0.22           # stationary std of each anchor's bias
    anchor_bias_time_constant_s: 2.0  # one anchor's bias moves by +-0.4 m within seconds
    # Robust fusion: full weight up to 2.5 sigma, a weight falling as (2.5/d)^2 beyond,
    # rejection past 4 sigma (Mahalanobis distance |r|/sqrt(S), compared as r^2/S > t^2).
    tdoa_full_weight_threshold: 2.5
    tdoa_rejection_threshold: 4.0
    # Nominal pairs (nominal_pairs / outside_nominal_variance_m2) are left unset.
    tdoa_max_lag_s: 0.05              # a TDOA this far from the newest IMU stamp is not fused
    # IMU and TDOA delivered up to this far apart are fused in stamp order: a TDOA that reaches
    # the node after the IMU moved on (a loaded machine serves the driver's topic late) is fused
    # at its stamp and the IMU after it propagated again, so the estimate is `replay`'s whatever
    # the load; meanwhile the odometry is forecast over that IMU, never delayed. Later TDOA are
    # counted stale. The live evaluation plays recordings with 60 (uwb_evaluation.live_flight).
    history_length_s: 1.0
    covariance_period_s: 0.01         # 100 Hz covariance propagation (as good as 200 Hz on every flight); the nominal state follows every IMU sample
    imu_gap_s: 0.01                   # longer IMU intervals are counted as gaps
    imu_max_gap_s: 0.5                # longer: a time jump
    initial_yaw_rad: 0.0
    initial_yaw_std_rad: 0.2
    # Zero-velocity and zero-rate updates while at rest (motors off, a handheld on a table).
    zero_velocity_updates: true
    rest_max_gyro_rad_s: 0.05          # mean rate, the gyro bias included
    rest_max_accel_deviation_m_s2: 0.5
    rest_accel_wander_floor_m_s2: 0.1  # the block's part means may differ this much even when its noise is less
    rest_gyro_wander_floor_rad_s: 0.005
    zero_velocity_std_m_s: 0.02
    rest_max_speed_m_s: 0.3           # an IMU cannot tell rest from constant velocity (a wheeled robot)
    # Multilateration fixes that start (and re-initialise) the filter.
    fix_window_s: 0.3
    fix_inlier_threshold_m: 0.3
    fix_min_inlier_fraction: 0.8
    fix_min_inlier_fraction_at_rest: 0.6
    fix_min_pairs: 6
    workspace_margin_m: 0.5
    # Never stop listening: a suspect block of updates re-initialises the position only when a
    # passing fix disagrees with the state by more than fix_disagreement_threshold std; a
    # stretch of max_unfused_s with no TDOA fused re-initialises from a fix or widens.
    lockout_window: 40
    lockout_rejection_fraction: 0.6
    lockout_median_nis: 3.0
    fix_disagreement_threshold: 4.0
    max_unfused_s: 0.5
    recovery_std_m: 1.0                 # widen position/velocity std to this when no fix passes
    # Which is wrong when a fix disagrees with the state: a disagreement that grew since a fix
    # 0.9 s earlier is the IMU's drift (its bias std widened to this), a steady one the position.
    recovery_accel_bias_std_m_s2: 2.0
