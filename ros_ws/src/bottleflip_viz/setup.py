from setuptools import find_packages, setup

package_name = 'bottleflip_viz'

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
    maintainer='bottleflip developers',
    maintainer_email='dev@bottleflip.example.com',
    description='The throw scene as MarkerArray and in a browser (viser); ROS 2 bags of throws in MCAP.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'viz_node = bottleflip_viz.viz_node:main',
            'recorder_node = bottleflip_viz.recorder_node:main',
            'bag = bottleflip_viz.bag_player_node:main',
        ],
    },
)
