"""Starting a cabrig node as a process: --help, rclpy init, executor, clean exit.

Every console script calls `run(NodeClass, help_text)`. `--help` (before any `--ros-args`)
prints the help and exits 0. SIGINT/SIGTERM end the run cleanly (exit 0). A `ConfigError`
raised while the node is built (or a parameter rclpy itself refuses, or a malformed
`--ros-args`) is printed as `error: ...` and exits 2, without a traceback. A node that finishes
its job calls `node.finish(code)`. The executor is rclpy's EventsExecutor (about twice the
message rate of the default one); `CABRIG_EXECUTOR=single` switches back to the
SingleThreadedExecutor. Before `rclpy.init` it applies cabrig's DDS network default (the
loopback profile unless the user chose otherwise, `cabrig_common.dds`; a bad choice is an
`error: ...`, exit 2). Nodes a node hosts in its process (`CabrigNode.companions`, e.g.
damper_mux's hosted controllers) are spun, closed and destroyed with it; once the node has
finished, a companion with a `draining()` method (the bag recorder composed with the plant) is
spun alone until it returns False, so that it stores what is still in flight. Never call the
EventsExecutor's spin() without a timeout (rclpy 7.1.6 hangs there); spin in slices as `run`
does. Once the node is built, everything allocated so far (the imported libraries, the model,
the node) is moved out of the garbage collector's reach (`gc.freeze()`): a full collection of
that heap took 46 ms on this machine under load (18 steps of the 400 Hz loop), and Python would
otherwise repeat it whenever enough of the run's own objects have outlived two younger
collections; the collector still collects what the run allocates afterwards.
"""

import gc
import os
import sys

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.task import Future

from .dds import DdsSetupError, apply_network_defaults
from .params import ConfigError


class CabrigNode(Node):
    """A Node that can end its own process with an exit code."""

    def __init__(self, name: str, **kwargs):
        super().__init__(name, **kwargs)
        self.exit_future = Future()
        self.companions: list[Node] = []  # nodes it hosts in its process (run spins them too)

    def finish(self, code: int = 0) -> None:
        if not self.exit_future.done():
            self.exit_future.set_result(code)


def wants_help(argv) -> bool:
    own = argv[1 : argv.index("--ros-args")] if "--ros-args" in argv else argv[1:]
    return "-h" in own or "--help" in own


def make_executor():
    kind = os.environ.get("CABRIG_EXECUTOR", "events")
    if kind == "single":
        return SingleThreadedExecutor()
    if kind != "events":
        raise ConfigError(f"CABRIG_EXECUTOR={kind!r}; valid: events, single")
    from rclpy.experimental import EventsExecutor

    return EventsExecutor()


def _drain(executor, node: CabrigNode) -> None:
    """Spin the companions that still store what is in flight, without the finished node."""
    waiting = [c for c in node.companions if hasattr(c, "draining")]
    if not waiting:
        return
    executor.remove_node(node)
    while rclpy.ok() and any([c.draining() for c in waiting]):
        executor.spin_once(timeout_sec=0.02)


def run(node_factory, help_text: str, argv=None) -> int:
    """Run the node built by `node_factory()` until it finishes or is signalled."""
    argv = list(sys.argv if argv is None else argv)
    if wants_help(argv):
        print(help_text.strip())
        return 0
    try:
        apply_network_defaults()
        rclpy.init(args=argv)
    except DdsSetupError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # rcl refuses the command line (e.g. a malformed -p)
        print(f"error: invalid command line: {exc}", file=sys.stderr)
        return 2
    node = None
    code = 0
    try:
        executor = make_executor()
        try:
            node = node_factory()
        except ParameterException as exc:  # rclpy refused a parameter value
            raise ConfigError(f"invalid parameter: {exc}") from None
        for n in (node, *node.companions):
            executor.add_node(n)
        gc.collect()
        gc.freeze()
        # rclpy 7.1.6's EventsExecutor never returns from spin() or from
        # spin_until_future_complete() without a timeout: spin in slices instead.
        while rclpy.ok() and not node.exit_future.done():
            executor.spin_until_future_complete(node.exit_future, timeout_sec=0.1)
        if node.exit_future.done():
            code = node.exit_future.result()
        _drain(executor, node)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 0
    except Exception:
        # A signal shuts the context down at any moment: a callback (or the node's
        # construction) that was publishing then fails. That is the signalled end, not an error.
        if rclpy.ok():
            raise
        code = 0
    finally:
        if node is not None:
            for n in (node, *node.companions):
                close = getattr(n, "close", None)
                if close:
                    close()
                n.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return code


def main_for(node_factory, help_text: str):
    """A console-script `main` for a node class."""

    def main(argv=None):
        sys.exit(run(node_factory, help_text, argv))

    return main
