#!/usr/bin/env bash
# Source this to use a set-up qf checkout: the virtual environment as the
# ament prefix (wheels) or on top of a sourced ROS install, plus the colcon
# install space of the qf packages.
#   source tools/qf_env.sh            # after tools/setup.sh
# The option --no-install skips the install space (used while building it).

_qf_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
_qf_venv="$_qf_root/.venv"
_qf_prepend() {  # _qf_prepend VAR DIR: put DIR first in the path list VAR
  local current="${!1:-}"
  case ":$current:" in *":$2:"*) ;; *) export "$1=$2${current:+:$current}" ;; esac
}

if [[ "${ROS_DISTRO:-}" != "jazzy" || "${AMENT_PREFIX_PATH:-}" == *"$_qf_venv"* ]]; then
  # wheels: the virtual environment itself is the ament prefix
  _qf_prepend AMENT_PREFIX_PATH "$_qf_venv"
  _qf_prepend CMAKE_PREFIX_PATH "$_qf_venv"
  _qf_prepend LD_LIBRARY_PATH "$_qf_venv/lib"
fi
_qf_prepend PATH "$_qf_venv/bin"
export VIRTUAL_ENV="$_qf_venv"

if [[ "${1:-}" != "--no-install" && -f "$_qf_root/install/local_setup.bash" ]]; then
  # colcon's own environment hooks: PYTHONPATH, LD_LIBRARY_PATH, AMENT_PREFIX_PATH
  # shellcheck disable=SC1091
  source "$_qf_root/install/local_setup.bash"
fi
# A run stays on this host unless told otherwise (see README: several hosts).
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
unset _qf_root _qf_venv
