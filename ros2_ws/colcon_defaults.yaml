# colcon defaults for the voxpose workspace; `voxpose` points COLCON_DEFAULTS_FILE here.
# Paths are relative to ros2_ws/, where colcon runs.
build:
  base-paths: ["../src"]
  build-base: build
  install-base: install
  cmake-args: ["-DBUILD_TESTING=OFF", "-DPython3_FIND_VIRTUALENV=ONLY"]
test:
  base-paths: ["../src"]
  build-base: build
  install-base: install
