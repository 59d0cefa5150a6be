from setuptools import find_packages, setup

package_name = "arm_control"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="arm maintainers",
    maintainer_email="maintainers@arm-robotics.org",
    description="See package.xml",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "trajectory = arm_control.trajectory_node:main",
            "controller = arm_control.controller_node:main",
            "analyze = arm_control.analyze:main",
            "offline = arm_control.offline:main",
            "sweep = arm_control.sweep:main",
        ],
        # the declared registry of the graph's nodes (arm_sim.registry)
        "arm.parameters": [
            "controller = arm_control.controller_params:CONTROLLER",
            "trajectory = arm_control.trajectory_params:TRAJECTORY",
        ],
        "arm.nodes": [
            "controller = arm_control.controller_node:ControllerNode",
            "trajectory = arm_control.trajectory_node:TrajectoryNode",
        ],
    },
)
