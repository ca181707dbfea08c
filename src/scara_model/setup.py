from setuptools import find_packages, setup

package_name = 'scara_model'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['data/*.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/urdf', ['urdf/scara.urdf']),
    ],
    install_requires=['setuptools', 'numpy', 'PyYAML'],
    zip_safe=True,
    extras_require={'test': ['pytest']},
    maintainer='vsfuzzy developers',
    maintainer_email='dev@vsfuzzy.invalid',
    description='The SCARA robot model: constants, kinematics, dynamics, conversions (pure '
    'Python).',
    license='Apache-2.0',
    entry_points={'console_scripts': ['urdf = scara_model.urdf:main']},
)
