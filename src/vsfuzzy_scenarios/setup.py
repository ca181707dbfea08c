from glob import glob

from setuptools import find_packages, setup

package_name = 'vsfuzzy_scenarios'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config/scenarios', glob('config/scenarios/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    extras_require={'test': ['pytest']},
    maintainer='vsfuzzy developers',
    maintainer_email='dev@vsfuzzy.invalid',
    description='Scenarios of vsfuzzy, pure (no ROS graph, no process): the scenario YAMLs, their '
    'loading, overrides and validation, the shipped tuned configurations, and a scenario run '
    'in-process.',
    license='Apache-2.0',
)
