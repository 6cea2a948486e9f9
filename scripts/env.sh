# Source me (bash): activates .venv and the colcon workspace overlay.
#   source scripts/env.sh
# Sets ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a random ROS_DOMAIN_ID unless you
# already set them, so nothing you start from this shell talks beyond loopback.
# Where the ros2 CLI is absent (PyPI-only ROS), defines a `ros2 run PKG EXE` shim.
_logo_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
if [ ! -f "$_logo_root/install/setup.bash" ]; then
    echo "error: $_logo_root/install/setup.bash is missing: run scripts/bootstrap first" >&2
    return 1
fi
# shellcheck disable=SC1091
source "$_logo_root/.venv/bin/activate"
# The venv holds the ROS wheels' ament index; it must stay on the prefix path.
export AMENT_PREFIX_PATH="$VIRTUAL_ENV"
_logo_nounset=$(set +o | grep nounset)
set +u
# shellcheck disable=SC1091
source "$_logo_root/install/setup.bash"
eval "$_logo_nounset"
export PATH="$_logo_root/install/logo_agent/lib/logo_agent:$PATH"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( (RANDOM % 100) + 1 ))}"
if ! command -v ros2 >/dev/null 2>&1 || [ "$(type -t ros2)" = function ]; then
    ros2() {
        if [ "${1:-}" != run ] || [ $# -lt 3 ]; then
            echo 'ros2 shim: only `ros2 run PKG EXECUTABLE [args]` is available here' >&2
            return 2
        fi
        local pkg="$2" exe="$3" prefix
        shift 3
        local IFS=:
        for prefix in $AMENT_PREFIX_PATH; do
            if [ -x "$prefix/lib/$pkg/$exe" ]; then
                "$prefix/lib/$pkg/$exe" "$@"
                return $?
            fi
        done
        echo "ros2 shim: no executable '$exe' in package '$pkg'" >&2
        return 1
    }
fi
unset _logo_root _logo_nounset
