# bottleflip on apt ROS 2 Jazzy, for users who have Docker.
# A thin wrapper around scripts/setup.sh: with /opt/ros/jazzy present, setup.sh
# uses that ROS (and its real ros2 CLI) instead of the PyPI wheels.
# Not built in the project's CI (no Docker engine there); see README.md.
FROM ros:jazzy
RUN apt-get update && apt-get install -y --no-install-recommends \
      python3-venv python3-pip python3-colcon-common-extensions build-essential \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /bottleflip
COPY . /bottleflip
# ros:jazzy ships Python 3.12 (Ubuntu 24.04), as the wheels and setup.sh expect.
RUN bash scripts/setup.sh
ENV FASTDDS_BUILTIN_TRANSPORTS=SHM
CMD ["bash", "scripts/start_all.sh", "--throw"]
