import runpy
from pathlib import Path

from setuptools import find_packages, setup

# the executables come from qf's one registry of node kinds (stdlib only, read by path)
_REGISTRY = Path(__file__).resolve().parent.parent / 'qf_core' / 'qf_core' / 'node_kinds.py'
console_scripts = runpy.run_path(str(_REGISTRY))['console_scripts']

package_name = 'qf_plant_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='qf developers',
    maintainer_email='dev@qf.invalid',
    description="Simulated quadcopter plant: the paper's nonlinear model (eq. 2) "
                "integrated with RK4.",
    license='Apache-2.0',
    entry_points={
        'console_scripts': console_scripts(package_name),
    },
)
