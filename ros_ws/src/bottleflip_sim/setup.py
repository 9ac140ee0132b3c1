import os
from glob import glob

from setuptools import find_packages, setup

package_name = 'bottleflip_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        (os.path.join('share', package_name, 'config'), glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='bottleflip developers',
    maintainer_email='dev@bottleflip.example.com',
    description='PyBullet simulator of the bottleflip world and its ROS node.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'bottleflip_sim = bottleflip_sim.sim_node:main',
        ],
    },
)
