from glob import glob

from setuptools import find_packages, setup

package_name = 'anat_viz'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    extras_require={'test': ['pytest']},
    zip_safe=False,
    maintainer='ANAT developers',
    maintainer_email='dev@anat.invalid',
    description='The ANAT seen by the ROS world: robot_description, tf, markers.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'anat_state_publisher = anat_viz.state_publisher_node:main',
            'anat_markers = anat_viz.markers_node:main',
        ],
    },
)
