from setuptools import find_packages, setup

package_name = 'anat_bench'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    extras_require={'test': ['pytest']},
    zip_safe=False,
    maintainer='ANAT developers',
    maintainer_email='dev@anat.invalid',
    description='The ANAT benchmark (make bench): cores, middleware ping-pong, the '
                'real-time loop, lockstep speed, the serial link and the firmware.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'anat_benchmark = anat_bench.benchmark:main',
            'anat_pingpong = anat_bench.pingpong_cli:main',
        ],
    },
)
