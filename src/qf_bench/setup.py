from setuptools import find_packages, setup

package_name = 'qf_bench'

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
    description=('The benchmarks of qf (maths, codecs, hand-off, signing, runs) and the chaos'
                 ' schedule.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [],
    },
)
