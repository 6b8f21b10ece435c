from glob import glob

from setuptools import find_packages, setup

package_name = 'quad_controller'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='APF quadrotor maintainers',
    maintainer_email='maintainers@apf-quadrotor.dev',
    description='Trajectory design and nested PD control of a quadrotor',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'quad_controller_node = quad_controller.controller_node:main',
        ],
    },
)
