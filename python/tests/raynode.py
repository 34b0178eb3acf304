"""`ray start` for the test cluster, kept on the loopback interface.

Run with RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0 in the environment: Ray then gives every process of a
node the address 127.0.0.1 instead of the machine's outward address, so the test cluster sends
nothing beyond loopback. That switch also makes `ray start` refuse to add worker nodes (it is
meant for laptops), so for this one process the guard is lifted and the node address pinned to
127.0.0.1; the node's own processes inherit the environment. A real cluster needs none of this:
use `ray start` as docs/python.md shows.
"""

import sys

import ray._private.ray_constants as ray_constants
import ray._private.services as services

ray_constants.ENABLE_RAY_CLUSTER = True
services.get_node_ip_address = lambda address=None: "127.0.0.1"

from ray.scripts.scripts import main  # noqa: E402

sys.exit(main())
