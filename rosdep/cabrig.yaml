# rosdep keys cabrig's package.xml files use that rosdistro's rosdep/python.yaml does not define
# (checked against ros/rosdistro; tests/cabrig_common/test_packaging.py keeps this in step with
# the imports). All are pip packages; the versions cabrig is tested with are in constraints.txt.
# Register once:
#   echo "yaml file://$PWD/rosdep/cabrig.yaml" | sudo tee /etc/ros/rosdep/sources.list.d/50-cabrig.list
#   rosdep update && rosdep install --from-paths src --ignore-src -y
python3-mcap-pip:
  debian:
    pip:
      packages: [mcap]
  ubuntu:
    pip:
      packages: [mcap]
python3-lz4-pip:
  debian:
    pip:
      packages: [lz4]
  ubuntu:
    pip:
      packages: [lz4]
python3-zstandard-pip:
  debian:
    pip:
      packages: [zstandard]
  ubuntu:
    pip:
      packages: [zstandard]
python3-optuna-pip:
  debian:
    pip:
      packages: [optuna]
  ubuntu:
    pip:
      packages: [optuna]
python3-tqdm-pip:
  debian:
    pip:
      packages: [tqdm]
  ubuntu:
    pip:
      packages: [tqdm]
