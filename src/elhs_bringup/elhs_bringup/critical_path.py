"""The bench PC's critical path in one process, as ros2_control runs it.

The plant (``plant_sim``) or the CAN bridge (``daq_bridge``), the EDO and the
controller are composed: the same three nodes, with the same names, parameters,
topics and diagnostics as when they run apart, but the state, the estimate and the
command are handed from node to node by a direct call, so a sample goes from the
plant (or the last sensor frame) to the valve in one thread, with no DDS hop and no
executor wake-up between. Everything is still published (the recorder, Foxglove and
``elhs_bringup.run``'s monitor see the usual topics). The recorder runs apart.

The source rule stays: each node checks on every hand-over that the one named node
is the only publisher on that topic (:meth:`elhs_ros.node.ElhsNode.local_input`).
Real time only (in lockstep the DDS round trip paces the loop at a rate the recorder
keeps up with; composed, it would not be paced).
"""

from __future__ import annotations

from elhs_controller.controller_node import ControllerNode
from elhs_controller.edo_node import EdoNode
from elhs_ros.node import ElhsNode, spin_nodes

__all__ = ["PLANTS", "bridge_nodes", "main_can", "main_sim", "sim_nodes"]


def _control() -> tuple[EdoNode, ControllerNode]:
    edo = EdoNode(subscribe=False)
    controller = ControllerNode(subscribe=False)
    edo.local_state_sink = controller.on_state
    edo.local_sink = controller.on_estimate
    return edo, controller


def sim_nodes() -> list[ElhsNode]:
    from elhs_plant_sim.plant_node import PlantSimNode

    plant = PlantSimNode(local_commands=True)
    edo, controller = _control()
    plant.local_state_sink = edo.on_local_state
    controller.local_command_sink = plant.on_local_command
    return [plant, edo, controller]


def bridge_nodes() -> list[ElhsNode]:
    from elhs_daq_bridge.bridge_node import BridgeNode

    bridge = BridgeNode(local_commands=True)
    edo, controller = _control()
    # the chain runs on the bridge's receive thread: the EDO's and controller's own
    # work on the executor thread (poll, parameter changes) takes the same lock
    edo.critical_lock = controller.critical_lock = bridge.lock
    bridge.local_state_sink = edo.on_local_state
    controller.local_command_sink = bridge.on_local_command
    return [bridge, edo, controller]


def main_sim(args: list[str] | None = None) -> int:
    return spin_nodes(sim_nodes, args, composed=True)


def main_can(args: list[str] | None = None) -> int:
    return spin_nodes(bridge_nodes, args, composed=True)


PLANTS = {"sim": main_sim, "can": main_can}


if __name__ == "__main__":  # python -m elhs_bringup.critical_path sim|can [--ros-args ...]
    import sys

    if len(sys.argv) < 2 or sys.argv[1] not in PLANTS:
        print("usage: python -m elhs_bringup.critical_path sim|can [--ros-args ...]",
              file=sys.stderr)  # fmt: skip
        sys.exit(2)
    plant = sys.argv.pop(1)
    sys.exit(PLANTS[plant]())
