from setuptools import find_packages, setup

package_name = 'anat_ros_util'
PROFILES = [f'{package_name}/fastdds_profile.xml',
            f'{package_name}/fastdds_localhost_profile.xml']

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['*.xml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        # The Fast DDS profiles, also where a launch file or a shell can name them.
        ('share/' + package_name, ['package.xml', *PROFILES]),
    ],
    install_requires=['setuptools'],
    extras_require={'test': ['pytest']},
    zip_safe=False,
    maintainer='ANAT developers',
    maintainer_email='dev@anat.invalid',
    description='The rclpy node toolbox of the ANAT packages.',
    license='Apache-2.0',
)
