from glob import glob

from setuptools import find_packages, setup

package_name = 'apf_mission'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/rviz', glob('rviz/*.rviz')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='APF quadrotor maintainers',
    maintainer_email='maintainers@apf-quadrotor.dev',
    description='Mission runner: every node and the recorder together, flown and reported',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'apf_mission = apf_mission.mission_cli:main',
            'mission_monitor_node = apf_mission.monitor_node:main',
        ],
    },
)
