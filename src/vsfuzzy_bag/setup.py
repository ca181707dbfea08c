from setuptools import find_packages, setup

package_name = 'vsfuzzy_bag'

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
    extras_require={'test': ['pytest']},
    maintainer='vsfuzzy developers',
    maintainer_email='dev@vsfuzzy.invalid',
    description='The bag tools of vsfuzzy (the rosbag2 role): the MCAP bag reader and writer, the '
    'recorder, the player, the flood publisher of the recorder benchmark, and the live-view '
    'options the tools share.',
    license='Apache-2.0',
)
