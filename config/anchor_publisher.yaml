# anchor_publisher: publishes an anchor constellation (latched) as uwb_tdoa_msgs/AnchorArray
# on `anchors` and as RViz markers on `anchor_markers`.
/**/anchor_publisher:
  ros__parameters:
    # A path, or package://<package>/<path inside its share directory>.
    anchors_file: package://uwb_common/config/anchors/util_0426.yaml
    marker_scale_m: 0.2
