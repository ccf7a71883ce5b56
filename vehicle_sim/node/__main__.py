"""python -m vehicle_sim.node [--ros-args ...]: the node (console script vehicle_sim_node)."""
import sys

from vehicle_sim.node.shell import main

sys.exit(main())
