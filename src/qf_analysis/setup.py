from setuptools import find_packages, setup

package_name = 'qf_analysis'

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
    description=('Analysis of recorded qf runs: typed run data from a bag, the paper\'s metrics '
                 'and figures, the report and the run summary.'),
    license='Apache-2.0',
)
