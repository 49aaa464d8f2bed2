# shellcheck shell=bash
# Environment of the workspace. Source it (bash): `. scripts/env.sh`.
#
# Used by every Makefile recipe (through scripts/with-env.sh) and by the tests.
#  1. ROS: /opt/ros/jazzy/setup.bash when a system Jazzy is installed (then .venv,
#     if present, is a --system-site-packages venv holding only the pure-Python
#     extras); otherwise the .venv built by scripts/setup.sh from the PyPI wheels.
#     ELHS_ROS=venv forces the PyPI venv even when /opt/ros/jazzy exists.
#  2. The colcon workspace overlay, install/setup.bash, when it has been built
#     (not with ELHS_NO_OVERLAY=1, which scripts/colcon_build.sh sets to build it).
#     ELHS_INSTALL_BASE=DIR overlays DIR/setup.bash instead of install/ (a tree
#     built elsewhere, e.g. by tests/installs with a plain `colcon build`).
#  3. DDS settings: discovery stays on this host (LOCALHOST), a default
#     ROS_DOMAIN_ID (kept if already set) and Fast DDS as the RMW.
#
# Safe to source more than once and from shells running with `set -eu`.

_elhs_root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
_elhs_venv="$_elhs_root/.venv"
_elhs_opts=$-
set +u  # the ROS, colcon and venv scripts read unset variables

# Prepend $2 to the colon-separated variable named $1 unless already present.
_elhs_prepend() {
  local current=${!1:-}
  case ":$current:" in
    *":$2:"*) ;;
    *) export "$1=$2${current:+:$current}" ;;
  esac
}

if [ -f /opt/ros/jazzy/setup.bash ] && [ "${ELHS_ROS:-}" != venv ]; then
  export ELHS_ROS_SOURCE=system
  # shellcheck disable=SC1091
  . /opt/ros/jazzy/setup.bash
  if [ -f "$_elhs_venv/bin/activate" ]; then
    # shellcheck disable=SC1091
    VIRTUAL_ENV_DISABLE_PROMPT=1 . "$_elhs_venv/bin/activate"
  fi
elif [ -f "$_elhs_venv/bin/activate" ]; then
  export ELHS_ROS_SOURCE=venv
  # shellcheck disable=SC1091
  VIRTUAL_ENV_DISABLE_PROMPT=1 . "$_elhs_venv/bin/activate"
  # The venv is a ROS prefix (lib/, share/, share/ament_index/).
  _elhs_prepend CMAKE_PREFIX_PATH "$_elhs_venv"
  _elhs_prepend AMENT_PREFIX_PATH "$_elhs_venv"
  # The wheels' .pth bootstrapper would re-exec every Python with these library
  # dirs on LD_LIBRARY_PATH (in hash order). Set them here once, in a fixed order,
  # for Python and non-Python processes alike, and tell the bootstrapper so. A
  # guard inherited from another venv would otherwise leave our libraries out.
  for _elhs_d in "$_elhs_venv"/lib/python3.*/site-packages/ros_*.libs; do
    [ -d "$_elhs_d" ] && _elhs_prepend LD_LIBRARY_PATH "$_elhs_d"
  done
  _elhs_prepend LD_LIBRARY_PATH "$_elhs_venv/lib"
  export _ROS_WHEELS_BOOTSTRAP_COMPLETE=1
else
  echo "scripts/env.sh: no ROS found: neither /opt/ros/jazzy nor $_elhs_venv;" \
    "run 'make setup'" >&2
fi

_elhs_install=${ELHS_INSTALL_BASE:-$_elhs_root/install}
if [ -z "${ELHS_NO_OVERLAY:-}" ]; then
  if [ -f "$_elhs_install/setup.bash" ]; then
    # shellcheck disable=SC1091
    . "$_elhs_install/setup.bash"
  elif [ -n "${ELHS_INSTALL_BASE:-}" ]; then
    echo "scripts/env.sh: ELHS_INSTALL_BASE=$ELHS_INSTALL_BASE has no setup.bash" >&2
  fi
fi

export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-57}"
export RMW_IMPLEMENTATION=rmw_fastrtps_cpp
export ELHS_ROOT="$_elhs_root"

case $_elhs_opts in *u*) set -u ;; esac
unset _elhs_root _elhs_venv _elhs_opts _elhs_d _elhs_install
unset -f _elhs_prepend
