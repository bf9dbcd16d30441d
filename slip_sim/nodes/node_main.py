"""The ``main()`` every node shares: init, build, spin until Ctrl-C / SIGTERM, clean up; a user
mistake (bad config, bad parameter) is one line on stderr and exit code 2, never a traceback."""

from __future__ import annotations

import signal
import sys
from collections.abc import Callable, Sequence
from typing import TypeVar

import rclpy
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.node import Node

N = TypeVar("N", bound=Node)
_STOP: list[int] = []


def _request_stop(signum: int, frame: object) -> None:
    _STOP.append(signum)


def stop_requested() -> bool:
    """A SIGINT/SIGTERM arrived (only with ``run_node(..., own_signals=True)``)."""
    return bool(_STOP)


def spin_with(executor: Executor, node: Node) -> None:
    """Spin ``node`` on ``executor`` with ``spin_once`` until shutdown (``EventsExecutor.spin()``
    ignored SIGTERM in these wheels)."""
    executor.add_node(node)
    while rclpy.ok():
        executor.spin_once(timeout_sec=0.1)


def run_node(
    prog: str,
    factory: Callable[[], N],
    spin: Callable[[N], None],
    user_errors: tuple[type[BaseException], ...],
    argv: Sequence[str] | None = None,
    cleanup: Callable[[N], None] | None = None,
    own_signals: bool = False,
) -> int:
    """``own_signals``: rclpy installs no SIGINT/SIGTERM handler (the context stays usable after a
    signal, so ``spin`` can finish its work, e.g. the recorder draining its queues); ``spin`` must
    then return on :func:`stop_requested`."""
    if own_signals:
        from rclpy.signals import SignalHandlerOptions

        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, _request_stop)
        rclpy.init(args=list(argv) if argv is not None else sys.argv,
                   signal_handler_options=SignalHandlerOptions.NO)
    else:
        rclpy.init(args=list(argv) if argv is not None else sys.argv)
    node: N | None = None
    try:
        node = factory()
        spin(node)
    except user_errors as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            if cleanup is not None:
                cleanup(node)
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
