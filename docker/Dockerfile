# The full-ROS path: the same workspace built with colcon on the official ROS 2 Jazzy image,
# and the same tests. Build from the repository root:
#   docker build -f docker/Dockerfile -t fxts .
#   docker run --rm -it fxts                      # runs the test suite
#   docker run --rm -it fxts bash                 # a shell with ros2, ros2 bag, the workspace
FROM ros:jazzy

SHELL ["/bin/bash", "-c"]
ENV DEBIAN_FRONTEND=noninteractive PIP_BREAK_SYSTEM_PACKAGES=1

# System dependencies from the package manifests (rosdep keys), plus rosbag2's MCAP storage.
WORKDIR /ws
COPY src/ src/
# src/tf2_msgs stands in for ROS's tf2_msgs where the PyPI wheels lack it: here the real one
# comes with the image (ros-jazzy-tf2-msgs, which rosdep installs for segway_sim's manifest).
RUN touch src/tf2_msgs/COLCON_IGNORE \
 && apt-get update \
 && apt-get install -y --no-install-recommends python3-pip ros-jazzy-rosbag2-storage-mcap \
 && rosdep update --rosdistro jazzy \
 && rosdep install --from-paths src --ignore-src -y --rosdistro jazzy \
      --skip-keys "python3-osqp-pip python3-cvxpy-pip python3-clarabel-pip python3-mcap-pip python3-mcap-ros2-support-pip python3-foxglove-sdk-pip" \
 && rm -rf /var/lib/apt/lists/*

# The keys skipped above: Python packages Ubuntu 24.04 does not carry, pinned as on PyPI.
COPY docker/requirements-docker.txt /tmp/requirements-docker.txt
RUN python3 -m pip install --no-cache-dir -r /tmp/requirements-docker.txt

COPY . /ws
RUN touch src/tf2_msgs/COLCON_IGNORE && source /opt/ros/jazzy/setup.bash \
 && colcon build --symlink-install --cmake-args -DBUILD_TESTING=OFF

# The entrypoint sources ROS and the workspace, so `ros2 topic echo /segway/state` and
# `ros2 bag info runs/demo/run.mcap` work against our nodes in any shell of the container.
RUN printf 'source /opt/ros/jazzy/setup.bash\nsource /ws/install/setup.bash\n' >> /root/.bashrc
COPY docker/entrypoint.sh /entrypoint.sh
ENTRYPOINT ["/entrypoint.sh"]
CMD ["python3", "-m", "pytest", "tests"]
