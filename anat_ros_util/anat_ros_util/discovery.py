"""The Fast DDS profile every ANAT process uses: a restarted node hears the graph at once.

Two behaviours of Fast DDS 2.14 (Jazzy) let a node restarted into a running graph hear
nothing for up to 3 s (measured with a packet capture and the Fast DDS sources):

- A participant announces itself every 3 s (``leaseAnnouncement``). A newcomer announces
  itself; the others answer at once, but the newcomer sometimes does not take that
  first answer in, and then learns of each of them only at its next periodic
  announcement. The profiles announce every :data:`ANNOUNCEMENT_PERIOD_S`.
- With ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` the RMW adds the shared-memory
  transport. A process killed with SIGKILL leaves its port segment behind; its
  successor takes the same participant id, hence the same port, finds the segment
  abandoned and replaces it, while the other participants keep writing into the one
  they opened until Fast DDS's port check finds it dead (1-3 s). The LOCALHOST profile
  sends topic data over UDP on the loopback interface instead.

Pure (no rclpy): call :func:`use_discovery_profile` before ``rclpy.init``. It is used
unless the user chose otherwise: a profile file named in the environment, a
``DEFAULT_FASTRTPS_PROFILES.xml`` in the working directory (Fast DDS loads it when no
variable names one) or another RMW than Fast DDS. A user's own profile should carry the
same settings for the same restart times.
"""

from __future__ import annotations

import os
from collections.abc import MutableMapping
from pathlib import Path

#: [s] how often each participant announces itself (the profiles say the same; a test
#: checks it). Fast DDS's default is 3 s.
ANNOUNCEMENT_PERIOD_S = 0.25
#: The variable Fast DDS 2.x (Jazzy) reads the profile file from; 3.x reads the second.
PROFILE_VARIABLES = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')
#: The file Fast DDS loads from the working directory when no variable names one.
CWD_PROFILE = 'DEFAULT_FASTRTPS_PROFILES.xml'
#: The profile by ROS_AUTOMATIC_DISCOVERY_RANGE; any other range takes 'default'.
PROFILES = {'LOCALHOST': 'fastdds_localhost_profile.xml', 'default': 'fastdds_profile.xml'}


def profile_path(discovery_range: str = 'LOCALHOST') -> Path:
    """The ANAT participant profile for ``discovery_range`` (installed beside this module)."""
    return Path(__file__).with_name(PROFILES.get(discovery_range, PROFILES['default']))


def use_discovery_profile(environ: MutableMapping[str, str] | None = None,
                          cwd: Path | None = None) -> str | None:
    """Point Fast DDS at the ANAT profile unless the user chose one; the path, or None.

    Sets ``FASTRTPS_DEFAULT_PROFILES_FILE`` in ``environ`` (default: this process's
    environment, which the middleware reads at ``rclpy.init`` and child processes
    inherit) to the profile of its ``ROS_AUTOMATIC_DISCOVERY_RANGE``. Leaves everything
    as it is when a profile variable is set, when ``cwd`` (default: the working
    directory) holds ``DEFAULT_FASTRTPS_PROFILES.xml``, or when ``RMW_IMPLEMENTATION``
    names another middleware.
    """
    env = os.environ if environ is None else environ
    rmw = env.get('RMW_IMPLEMENTATION', '')
    if rmw and not rmw.startswith('rmw_fastrtps'):
        return None
    if any(env.get(name) for name in PROFILE_VARIABLES):
        return None
    if ((Path.cwd() if cwd is None else cwd) / CWD_PROFILE).is_file():
        return None
    path = str(profile_path(env.get('ROS_AUTOMATIC_DISCOVERY_RANGE', '')))
    env[PROFILE_VARIABLES[0]] = path
    return path
