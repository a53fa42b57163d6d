"""ament_python package suspension_baselines: skyhook and LQR, found through an entry point.

Built by colcon on a ROS 2 install; installed editable into .venv by scripts/setup.sh.
"""

from setuptools import find_packages, setup

package_name = "suspension_baselines"

setup(
    name=package_name,
    version="0.1.0",
    packages=sorted({package_name, *find_packages(include=[f"{package_name}.*"])}),
    package_data={package_name: ["py.typed"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="Active suspension rig maintainers",
    maintainer_email="rig@example.org",
    description="Skyhook and LQR baselines as suspension_controllers law plugins.",
    license="Apache-2.0",
    entry_points={
        # the law plugin API: name = module:Controller subclass (docs/writing_a_controller.md)
        "suspension_controllers.laws": [
            "skyhook = suspension_baselines.skyhook:Skyhook",
            "lqr = suspension_baselines.lqr:LinearQuadratic",
        ],
    },
)
