# rosdep keys for the Python packages rosdistro does not carry (installed from PyPI).
#   echo "yaml file://$PWD/rosdep/svea.yaml" | sudo tee /etc/ros/rosdep/sources.list.d/50-svea.list
#   rosdep update && rosdep install --from-paths src --ignore-src -y
python3-mcap-pip:
  ubuntu:
    pip:
      packages: [mcap]
python3-mcap-ros2-support-pip:
  ubuntu:
    pip:
      packages: [mcap-ros2-support]
python3-rosbags-pip:
  ubuntu:
    pip:
      packages: [rosbags]
python3-cantools-pip:
  ubuntu:
    pip:
      packages: [cantools]
python3-canopen-pip:
  ubuntu:
    pip:
      packages: [canopen]
python3-yourdfpy-pip:
  ubuntu:
    pip:
      packages: [yourdfpy]
