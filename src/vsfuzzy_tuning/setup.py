from setuptools import find_packages, setup

package_name = 'vsfuzzy_tuning'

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
    description='The fair tuner of the vsfuzzy control laws (Optuna: one objective, budget and '
    'trial count for every law, Pareto fronts, studies shared through PostgreSQL), its report, '
    'and the comparison of the tuned laws with the objective noise beside every difference.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'tune = vsfuzzy_tuning.tuner:main',
            'compare = vsfuzzy_tuning.compare:main',
            'bench = vsfuzzy_tuning.bench:main',
        ],
    },
)
