from glob import glob

from setuptools import find_packages, setup

package_name = 'anat_hw_bridge'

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
    description='ANAT hardware side: simulated plant (mock) and the microcontroller link.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'anat_mock_plant = anat_hw_bridge.mock_plant_node:main',
            'anat_serial_bridge = anat_hw_bridge.serial_bridge_node:main',
            'anat_mcu_emulator = anat_hw_bridge.mcu_emulator:cli',
            'anat_firmware_sim = anat_hw_bridge.firmware_sim:cli',
        ],
    },
)
