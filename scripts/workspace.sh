# Sourced by scripts/build.sh, scripts/sanitize.sh and test/install/run_install_check.sh: the
# package inside a catkin workspace is a directory of links to the checkout's top-level entries,
# not one link to the checkout. The checkout holds the workspaces (ws/, ws_sanitize/) and a link
# back to it would make roslaunch and rosrun (which walk the package directory) find every file
# again inside them.
# link_package REPO WS: makes WS/src/topo_em those links (the workspaces and out/ left out, and
# WS itself where it lies in the checkout), and drops links to entries the checkout no longer
# has.
link_package() {
  local repo=$1 ws=$2 pkg="$2/src/topo_em" entry name link
  [ -L "$pkg" ] && rm -f "$pkg"
  mkdir -p "$pkg"
  for entry in "$repo"/*; do
    name=$(basename "$entry")
    case "$name" in ws|ws_sanitize|out) continue ;; esac
    [ "$entry" = "$ws" ] && continue
    [ "$(readlink "$pkg/$name" 2>/dev/null)" = "$entry" ] || ln -sfn "$entry" "$pkg/$name"
  done
  for link in "$pkg"/*; do
    [ -e "$link" ] || rm -f "$link"
  done
}
