# lps_driver_node: Bitcraze Loco Positioning node (sniffer mode, USB) and LSM9DS1 IMU (I2C)
# -> uwb_tdoa_msgs/Tdoa on `tdoa`, sensor_msgs/Imu on `imu`, /diagnostics.
/**/lps_driver_node:
  ros__parameters:
    port: /dev/ttyACM0                # the LPS node's USB CDC ACM port (VID 0483, PID 5740)
    autostart: true                   # configure and activate at start-up (false: wait for a lifecycle manager)
    tdoa_frame_id: uwb_tag            # header.frame_id of Tdoa (the tag antenna)
    tdoa_variance_m2: 0.0             # published variance; 0 = the consumer uses its own noise model
    max_clock_offset_ppm: 50.0        # tag/anchor clock offsets beyond this are taken for garbage
    baseline_margin_m: 0.2            # accept |Δd| up to the anchor baseline plus this
    # Surveyed anchors (a path or package://): the baseline becomes the surveyed distance and a
    # time of flight more than surveyed_tof_tolerance_m off it is a corrupted frame (no checksum).
    anchors_file: ""
    surveyed_tof_tolerance_m: 0.5
    silent_anchor_timeout_s: 1.0      # an anchor not heard for this long is reported silent
    diagnostics_period_s: 1.0
    reconnect_backoff_max_s: 2.0      # retry interval cap while the USB device is gone
    publish_anchor_positions: false   # publish LPP anchor positions heard on air as AnchorArray on `anchors`
    anchors_frame_id: map
    imu_source: lsm9ds1               # lsm9ds1, or none when another node publishes the IMU
    imu_frame_id: imu_link
    i2c_bus: 1                        # /dev/i2c-1 on a Raspberry Pi
    i2c_address: 0x6B                 # LSM9DS1 accel/gyro (0x6A with SDO_AG low)
    imu_rate_hz: 476.0                # 14.9, 59.5, 119.0, 238.0, 476.0 or 952.0 (a float: 476 is refused as an integer)
    imu_accel_range_g: 4              # 2, 4, 8 or 16
    imu_gyro_range_dps: 500           # 245, 500 or 2000
    imu_accel_noise_stddev_m_s2: 0.02 # white noise per sample; quantisation of the range is added
    imu_gyro_noise_stddev_rad_s: 0.002
