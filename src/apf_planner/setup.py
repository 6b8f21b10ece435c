from glob import glob

from setuptools import find_packages, setup

package_name = 'apf_planner'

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
    description='Artificial Potential Field global path planner',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'apf_plan = apf_planner.plan_cli:main',
            'apf_planner_node = apf_planner.planner_node:main',
        ],
    },
)
