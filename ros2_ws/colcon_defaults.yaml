# Read by colcon when run from this directory: `cd ros2_ws && colcon build` builds the packages in ../src
# into ros2_ws/build and ros2_ws/install (git-ignored).
build:
  base-paths: ["../src"]
test:
  base-paths: ["../src"]
list:
  base-paths: ["../src"]
graph:
  base-paths: ["../src"]
info:
  base-paths: ["../src"]
