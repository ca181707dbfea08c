from setuptools import find_packages, setup

package_name = 'vsfuzzy_analysis'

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
    description='Analysis of vsfuzzy runs, pure (no process started): a bag read into a run, the '
    "metrics (ISE, floors, steady-state errors, the laws' measures), plots and reports, the "
    'analyse command.',
    license='Apache-2.0',
)
