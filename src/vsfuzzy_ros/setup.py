from setuptools import find_packages, setup

package_name = 'vsfuzzy_ros'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', ['config/fastdds_profiles.xml']),
    ],
    install_requires=['setuptools', 'PyYAML'],
    zip_safe=True,
    entry_points={'console_scripts': ['ros2cli = vsfuzzy_ros.ros2cli:main']},
    extras_require={'test': ['pytest']},
    maintainer='vsfuzzy developers',
    maintainer_email='dev@vsfuzzy.invalid',
    description='The ROS layer shared by the vsfuzzy nodes: parameters, QoS, JointState, node '
    'main loop.',
    license='Apache-2.0',
)
