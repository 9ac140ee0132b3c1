import os
from glob import glob

from setuptools import find_packages, setup

package_name = 'bottleflip_core'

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
    description='ROS-free contracts every bottleflip package builds on: typed scenario, robot model, trajectory and gripper events, release state, camera model, rotations, target checks; plus the one module that converts them to and from ROS messages.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [],
    },
)
