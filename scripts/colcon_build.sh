#!/usr/bin/env bash
# Build the packages of src/ with colcon in the ROS environment of scripts/env.sh,
# without any overlay (colcon warns when a workspace's own install/ is already in
# the environment): `scripts/colcon_build.sh [COLCON BUILD OPTIONS...]`.
#
# The one colcon command of the workspace. scripts/setup.sh calls it with
# --symlink-install for install/; tests/installs calls it without, as a bench PC
# builds, with --build-base and --install-base in a temporary directory (colcon's
# log goes where COLCON_LOG_PATH says, default log/). Extra options are passed on
# to `colcon build`.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
export ELHS_NO_OVERLAY=1
# shellcheck source=scripts/env.sh
. "$root/scripts/env.sh"
# colcon warns that the venv prefix in AMENT_PREFIX_PATH has no local_setup.*
# files: expected, the venv is a bare prefix whose environment env.sh sets.
exec colcon build --base-paths src \
  --event-handlers console_start_end+ summary+ \
  "$@" \
  --cmake-args -DCMAKE_BUILD_TYPE=Release -DBUILD_TESTING=OFF
