"""``slip-switch``: list and switch the control layers of a running system (ros2_control's
list_controllers / switch_controller).

Examples::

    slip-switch --list                                        # every layer node the simulator knows
    slip-switch --deactivate slip_event_layer                 # turn the event-to-event layer off
    slip-switch --activate slip_real_time_stiff --deactivate slip_real_time   # swap the real-time law
    slip-switch --activate slip_stride_layer --best-effort
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from slip_sim.cli.common import EXIT_FAILED, OneLineParser, fail

PROG = "slip-switch"


def build_parser() -> OneLineParser:
    parser = OneLineParser(
        prog=PROG, description="List the layer nodes of a running slip_biped system, or activate/deactivate some "
        "atomically at one control tick (calls /slip/switch_controller). A swap is one request: --activate the new "
        "node and --deactivate the node of the same role.",
        epilog="The system is found in ROS_DOMAIN_ID (slip-bringup prints the one it uses) or --domain-id; "
        "discovery is localhost-only unless --network.")
    parser.add_argument("--list", action="store_true", help="print the layer nodes (role, lifecycle state, active)")
    parser.add_argument("--activate", nargs="+", default=[], metavar="NODE", help="layer nodes to activate")
    parser.add_argument("--deactivate", nargs="+", default=[], metavar="NODE", help="layer nodes to deactivate")
    parser.add_argument("--best-effort", action="store_true",
                        help="apply what can be applied and report the rest (default: strict, all or nothing)")
    parser.add_argument("--domain-id", type=int, default=None, help="ROS domain id (default: ROS_DOMAIN_ID)")
    parser.add_argument("--network", action="store_true", help="discover beyond localhost")
    parser.add_argument("--timeout", type=float, default=10.0, help="seconds to wait for the simulator (default 10)")
    return parser


def format_controllers(statuses: Sequence[object]) -> list[str]:
    """The ``--list`` table: one line per layer node."""
    from slip_msgs_py.status_wire import ControllerEntry

    lines = [f"{'node':28s} {'role':10s} {'state':13s} {'active':6s} {'model':14s} on graph"]
    for status in statuses:
        e = ControllerEntry.from_status(status)
        lines.append(f"{e.name:28s} {e.role:10s} {e.state:13s} {'yes' if e.active else 'no':6s} {e.model:14s} "
                     f"{'yes' if e.alive else 'NO'}")
    return lines


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if not (args.list or args.activate or args.deactivate):
        fail(PROG, "nothing to do: give --list, --activate and/or --deactivate")
    from slip_sim.ros.launch import DomainError, client_environment

    try:
        domain = client_environment(args.domain_id, args.network)
    except DomainError as exc:
        fail(PROG, str(exc))
    import rclpy

    from slip_msgs_py.discovery import use_discovery_profile
    from slip_sim.ros import client as ros_client

    use_discovery_profile()
    rclpy.init(args=["--ros-args", "--disable-rosout-logs"], domain_id=domain)
    node = rclpy.create_node("slip_switch_cli")
    where = f"ROS_DOMAIN_ID {domain if domain is not None else 0}"
    try:
        if args.activate or args.deactivate:
            result = ros_client.switch(node, args.activate, args.deactivate, strict=not args.best_effort,
                                       timeout=args.timeout)
            print(f"{PROG}: {'ok' if result.successful else 'refused'}: {result.reason}")
            if not result.successful:
                return EXIT_FAILED
        if args.list:
            for line in format_controllers(ros_client.controllers(node, args.timeout)):
                print(line)
    except ros_client.ServiceError as exc:
        print(f"{PROG}: error: {exc} (is the system running in {where}? slip-bringup prints its domain)",
              file=sys.stderr)
        return EXIT_FAILED
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
