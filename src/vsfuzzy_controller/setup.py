from glob import glob

from setuptools import find_packages, setup

package_name = 'vsfuzzy_controller'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['data/*']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        (
            'share/' + package_name + '/config/tuned',
            glob('config/tuned/*.yaml') + glob('config/tuned/*.json'),
        ),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    extras_require={'test': ['pytest']},
    maintainer='vsfuzzy developers',
    maintainer_email='dev@vsfuzzy.invalid',
    description='The variable-structure fuzzy controller (fuzzy PD switching to a three-input '
    'fuzzy PID at steady state), the conventional fuzzy PD and a PID baseline: a '
    'pure core and the controller node.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'controller = vsfuzzy_controller.entry:controller',
        ],
    },
)
