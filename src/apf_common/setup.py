from setuptools import find_packages, setup

package_name = 'apf_common'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['profiles/*.xml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='APF quadrotor maintainers',
    maintainer_email='maintainers@apf-quadrotor.dev',
    description='Shared ROS 2 plumbing for the APF quadrotor stack.',
    license='Apache-2.0',
    entry_points={'console_scripts': []},
)
