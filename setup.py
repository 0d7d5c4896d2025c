from glob import glob
from os.path import isfile

from setuptools import find_packages, setup

package_name = 'dtwin_ros'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', [f for f in glob('config/*') if isfile(f)]),
        ('share/' + package_name + '/config/can', glob('config/can/*')),
        ('share/' + package_name + '/config/studies', glob('config/studies/*.yaml')),
        ('share/' + package_name + '/bags', glob('bags/*')),
        ('share/' + package_name + '/cycles', glob('cycles/*')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.xml')),
    ],
    package_data={package_name: ['py.typed']},
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='dtwin_ros developers',
    maintainer_email='dtwin@example.invalid',
    description='Digital twin of the Roam Air e-motorcycle powertrain as a ROS 2 node graph.',
    license='Apache-2.0',
    tests_require=['pytest'],
    python_requires='>=3.11',
    entry_points={
        'console_scripts': [
            'dtwin = dtwin_ros.cli.main:main',
        ] + [  # the nodes as ROS 2 executables: `ros2 run dtwin_ros battery --ros-args ...`
            'battery = dtwin_ros.nodes.twin.battery:main',
            'controller = dtwin_ros.nodes.twin.controller:main',
            'motor = dtwin_ros.nodes.twin.motor:main',
            'vehicle = dtwin_ros.nodes.twin.vehicle:main',
            'trip_player = dtwin_ros.replay.player_main:main',
            'validator = dtwin_ros.replay.validator_main:main',
            'dashboard = dtwin_ros.nodes.dashboard.node:main',
            'bridge_can = dtwin_ros.nodes.bridge.runner:main',
        ],
    },
)
