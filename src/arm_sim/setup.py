from setuptools import find_packages, setup

package_name = "arm_sim"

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
            "simulator = arm_sim.simulator_node:main",
            "recorder = arm_sim.recorder_node:main",
            "bringup = arm_sim.bringup:main",  # the alias of arm_bringup bringup (one release)
            "foxglove_bridge = arm_sim.foxglove_bridge:main",
        ],
        # the declared registry of the graph's nodes (arm_sim.registry)
        "arm.parameters": [
            "simulator = arm_sim.simulator_params:SIMULATOR",
            "recorder = arm_sim.recorder_params:RECORDER",
            "foxglove_bridge = arm_sim.bridge_params:FOXGLOVE_BRIDGE",
            "bringup = arm_sim.bringup_params:BRINGUP",
        ],
        "arm.nodes": [
            "simulator = arm_sim.simulator_node:SimulatorNode",
            "recorder = arm_sim.recorder_node:RecorderNode",
            "foxglove_bridge = arm_sim.foxglove_bridge:FoxgloveBridge",
        ],
    },
)
