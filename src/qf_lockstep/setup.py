from setuptools import find_packages, setup

package_name = 'qf_lockstep'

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
    description=('Lockstep sim time, both sides: the node side (participants, the step inbox,'
                 ' the process\'s shared plumbing, the host clock) and the clock side (the'
                 ' barrier and what it waits for).'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [],
    },
)
