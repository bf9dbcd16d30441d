"""``slip-switch``: switch control layers of a running system (ros2_control's switch_controller).

Examples::

    slip-switch --deactivate slip_event_layer                 # turn the event-to-event layer off
    slip-switch --activate slip_real_time_speed --deactivate slip_real_time   # swap the real-time law
    slip-switch --activate slip_stride_layer --best-effort
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from slip_sim.cli.common import EXIT_FAILED, OneLineParser, fail

PROG = "slip-switch"


def main(argv: Sequence[str] | None = None) -> int:
    parser = OneLineParser(prog=PROG, description="Activate/deactivate control-layer nodes of a running slip_biped "
                           "system atomically at one control tick (calls /slip/switch_controller).")
    parser.add_argument("--activate", nargs="+", default=[], metavar="NODE", help="layer nodes to activate")
    parser.add_argument("--deactivate", nargs="+", default=[], metavar="NODE", help="layer nodes to deactivate")
    parser.add_argument("--best-effort", action="store_true", help="apply what can be applied (default: strict)")
    parser.add_argument("--timeout", type=float, default=10.0, help="seconds to wait for the simulator")
    args = parser.parse_args(argv)
    if not args.activate and not args.deactivate:
        fail(PROG, "nothing to do: give --activate and/or --deactivate")
    import rclpy

    from slip_sim.ros import client as ros_client

    rclpy.init(args=["--ros-args", "--disable-rosout-logs"])
    node = rclpy.create_node("slip_switch_cli")
    try:
        result = ros_client.switch(node, args.activate, args.deactivate, strict=not args.best_effort)
    except ros_client.ServiceError as exc:
        print(f"{PROG}: error: {exc} (is the system running in this ROS_DOMAIN_ID?)", file=sys.stderr)
        return EXIT_FAILED
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    print(f"{PROG}: {'ok' if result.successful else 'refused'}: {result.reason}")
    return 0 if result.successful else EXIT_FAILED


if __name__ == "__main__":
    sys.exit(main())
