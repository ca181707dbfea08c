from setuptools import find_packages, setup

package_name = 'vsfuzzy_inference'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['data/*']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    extras_require={'test': ['pytest']},
    maintainer='vsfuzzy developers',
    maintainer_email='dev@vsfuzzy.invalid',
    description="The paper's fuzzy inference engine (YAML rule base, singleton inputs, min AND, "
    'Larsen product, sup-min composition, centre average) and its look-up tables with '
    'multilinear interpolation: a pure library, no ROS.',
    license='Apache-2.0',
)
