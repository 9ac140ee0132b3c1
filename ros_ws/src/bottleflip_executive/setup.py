import os
from glob import glob

from setuptools import find_packages, setup

package_name = 'bottleflip_executive'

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
    description='The throw executive: the state machine observe, perceive, grasp, plan, swing and release, land, report; its ROS and in-process backends; campaign records.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'executive_node = bottleflip_executive.executive_node:main',
        ],
    },
)
