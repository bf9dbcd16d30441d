"""ament_python package slip_biped (also installable with pip; dependencies pinned in requirements.txt)."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "slip_biped"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=["slip_sim", "slip_sim.*", "slip_control", "slip_control.*", "slip_msgs_py", "slip_msgs_py.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        (f"share/{PACKAGE}/config/ros", glob("config/ros/*.yaml") + glob("config/ros/*.xml")),
        (f"share/{PACKAGE}/config/foxglove", glob("config/foxglove/*.json")),
    ],
    python_requires=">=3.10",
    # what the package needs to import and run, as lower bounds (requirements.txt is the exact, tested lock;
    # in a colcon workspace the ROS packages come from the ROS install, as package.xml declares)
    install_requires=[
        "ros-jazzy-rclpy[fastrtps]>=7.1", "ros-jazzy-common-interfaces>=5.3", "numpy>=2.0", "scipy>=1.13",
        "rosbags>=0.10", "pyyaml>=6.0", "matplotlib>=3.8", "pillow>=10.0", "numba>=0.60", "dask>=2024.1",
        "distributed>=2024.1", "mcap>=1.1", "foxglove-sdk>=0.30", "mujoco>=4.0",
    ],
    zip_safe=True,
    maintainer="slip_biped maintainers",
    maintainer_email="maintainers@slip-biped.invalid",
    description="Spring-mass runner simulation, layered hip-torque control and stability analysis (Shen 2014).",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "slip-analyze = slip_sim.cli.analyze:main",
            "slip-tune = slip_sim.cli.tune:main",
            "slip-check = slip_sim.cli.check:main",
            "slip-reproduce = slip_sim.cli.check:main_old_name",
            "slip-bringup = slip_sim.cli.bringup:main",
            "slip-switch = slip_sim.cli.switch:main",
            "slip-record = slip_sim.nodes.recorder:main",
            "slip-stability-monitor = slip_sim.nodes.stability_monitor:main",
            "slip-params = slip_sim.cli.params:main",
            "slip-live-view = slip_sim.nodes.live_view:main",
            "slip-bag = slip_sim.cli.bag:main",
            "slip-sim = slip_sim.nodes.simulator:main",
            "slip-mujoco-plant = slip_sim.nodes.mujoco_plant:main",
            "slip-real-time = slip_control.nodes.real_time:main",
            "slip-estimator = slip_control.nodes.estimator:main",
            "slip-controller-manager = slip_control.nodes.controller_manager:main",
            "slip-one-leg-real-time = slip_control.nodes.one_leg_real_time:main",
            "slip-monopod-real-time = slip_control.nodes.one_leg_real_time:main_old_name",
            "slip-event-layer = slip_control.nodes.event_layer:main",
            "slip-stride-layer = slip_control.nodes.stride_layer:main",
        ],
    },
)
