from glob import glob

from setuptools import find_packages, setup

package_name = 'anat_bringup'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml') + glob('config/*.rviz')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
    ],
    install_requires=['setuptools'],
    extras_require={'test': ['pytest']},
    zip_safe=False,
    maintainer='ANAT developers',
    maintainer_email='dev@anat.invalid',
    description='The ANAT graph defined once: its nodes, processes and parameters, the '
                'launch file, anat_graph.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'anat_graph = anat_bringup.graph_cli:main',
        ],
    },
)
