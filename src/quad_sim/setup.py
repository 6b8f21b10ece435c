from setuptools import find_packages, setup

package_name = 'quad_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='APF quadrotor maintainers',
    maintainer_email='maintainers@apf-quadrotor.dev',
    description='Quadrotor rigid-body and motor simulator',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'quad_sim_node = quad_sim.sim_node:main',
            'quad_sim_openloop = quad_sim.openloop_cli:main',
        ],
    },
)
