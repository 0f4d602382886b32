# Source me: `source env.sh` gives a shell with the venv, the built workspace and DDS kept on
# loopback. Sets up what is missing first (scripts/setup.sh; seconds when nothing changed).
# Any node then runs by its installed executable, e.g.
#   install/uwb_common/lib/uwb_common/anchor_publisher --ros-args --params-file config/anchor_publisher.yaml
_uwb_root="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
if "$_uwb_root/scripts/setup.sh"; then
  # shellcheck disable=SC1091
  source "$_uwb_root/.venv/bin/activate"
  export AMENT_PREFIX_PATH="$_uwb_root/.venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
  # colcon's setup scripts reference unset variables; relax nounset while sourcing them.
  _uwb_nounset="$(set +o | grep nounset)"; set +u
  # The ros2 command and launch, where scripts/setup.sh built them (no /opt/ros/jazzy).
  if [[ -f "$_uwb_root/.ros2_tools/install/local_setup.bash" ]]; then
    # shellcheck disable=SC1091
    source "$_uwb_root/.ros2_tools/install/local_setup.bash"
  fi
  # shellcheck disable=SC1091
  source "$_uwb_root/install/setup.bash"
  eval "$_uwb_nounset"; unset _uwb_nounset
  # Never let DDS discovery leave this machine, nor DDS listen on any address but 127.0.0.1.
  export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
  export FASTRTPS_DEFAULT_PROFILES_FILE="$_uwb_root/config/dds/fastdds_loopback.xml"
  unset ROS_STATIC_PEERS ROS_DISCOVERY_SERVER
else
  echo "env.sh: setup failed; see the messages above" >&2
fi
unset _uwb_root
