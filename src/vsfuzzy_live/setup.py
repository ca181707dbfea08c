from setuptools import find_packages, setup

package_name = 'vsfuzzy_live'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', ['config/foxglove_layout.json']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    extras_require={'test': ['pytest']},
    maintainer='vsfuzzy developers',
    maintainer_email='dev@vsfuzzy.invalid',
    description='The live view of vsfuzzy (the foxglove_bridge role): a run or a replayed bag '
    "served over the Foxglove WebSocket protocol, and Foxglove's layout for it.",
    license='Apache-2.0',
)
