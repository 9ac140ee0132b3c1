from glob import glob

from setuptools import find_packages, setup

package_name = 'bottleflip_planner'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/config/envelope', glob('config/envelope/*.json')),
        ('share/' + package_name + '/config/throw_envelope', glob('config/throw_envelope/*.json')),
        ('share/' + package_name + '/config/plan_library', glob('config/plan_library/*.json')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='bottleflip developers',
    maintainer_email='dev@bottleflip.example.com',
    description='Release, swing and grasp planning services.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'planner_node = bottleflip_planner.planner_node:main',
        ],
    },
)
