"""The ROS side every node shares: parameters from a table, one ``main()``, guarded callbacks.

- :class:`ParamBinding` declares a node's :class:`~apf_common.params.ParamTable` (descriptor with
  description and range per field), validates every set request against the whole table (single
  values and cross-field rules) before it is applied, and hands the new table to the node.
- :func:`run_nodes` is the one ``main()`` idiom: it creates the nodes, spins them on one
  executor, stops them on SIGINT/SIGTERM, and always lets each node send its safe output
  (:meth:`SafeStop.stop_safely`) before the context goes down. Exit codes: :data:`EXIT_OK`,
  :data:`EXIT_CONFIG` (invalid parameters or files: fix the configuration),
  :data:`EXIT_FAILURE` (the node could not start, e.g. hardware).
- :class:`CallbackGuard` wraps subscription, timer and service callbacks: an exception is caught
  at the node boundary, logged (rate-limited, with the reason), counted for ``/diagnostics``,
  the node's safe output is sent, and the node goes on.
"""
from __future__ import annotations

import functools
import signal
import time
from collections.abc import Callable, Sequence
from types import FrameType
from typing import Any, Generic, Protocol, TypeVar

import rclpy
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterException,
)
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from apf_common.params import ParamError, ParamSpec, ParamTable, unknown_name_error

EXIT_OK = 0
EXIT_FAILURE = 1  # the node could not start (hardware, a resource), or died
EXIT_CONFIG = 2  # invalid parameters or configuration files: fix them and start again

# The executor wakes at least this often (steady clock), so a signal is handled promptly even when
# no callback is due (with use_sim_time and a stopped /clock no ROS timer ever fires) [s].
SPIN_WAKE_S = 0.1

P = TypeVar('P', bound=ParamTable)
F = TypeVar('F', bound=Callable[..., Any])


class ConfigError(ValueError):
    """A node's configuration (a file it was given, a combination of values) is unusable."""


class SafeStop(Protocol):
    """A node with a safe output (a zero command, ESTOP) to send on shutdown and on faults."""

    def stop_safely(self) -> None:
        """Send the safe output; must not raise."""


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """The ``ParameterDescriptor`` of one table field: type, description, range, read-only.

    Float parameters use ``dynamic_typing`` so that an integer literal (``rate_hz:=20``) is
    accepted; the table check then converts it and refuses anything that is not a number.
    """
    d = ParameterDescriptor(description=spec.description, read_only=spec.read_only)
    lo, hi = spec.min_value, spec.max_value
    kind = spec.kind
    if kind == 'bool':
        d.type = ParameterType.PARAMETER_BOOL
    elif kind == 'int':
        d.type = ParameterType.PARAMETER_INTEGER
        if lo is not None and hi is not None:
            d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
    elif kind == 'bool_array':
        d.type = ParameterType.PARAMETER_BOOL_ARRAY
    elif kind == 'str_array':
        d.type = ParameterType.PARAMETER_STRING_ARRAY
        if spec.choices:
            d.additional_constraints = f'each one of: {", ".join(spec.choices)}'
    elif kind in ('float', 'float_array'):
        d.dynamic_typing = True
        if lo is not None and hi is not None:
            # step=0.0: continuous; rclpy rejects values off a non-zero step grid.
            d.floating_point_range = [FloatingPointRange(from_value=float(lo),
                                                         to_value=float(hi), step=0.0)]
    else:
        d.type = ParameterType.PARAMETER_STRING
        if spec.choices:
            d.additional_constraints = f'one of: {", ".join(spec.choices)}'
    return d


def _default_value(spec: ParamSpec) -> Any:
    return list(spec.default) if spec.kind.endswith('_array') else spec.default


class ParamBinding(Generic[P]):
    """A node's parameters, declared from its table and validated as a whole on every change.

    Args:
        node: the node; create it with ``allow_undeclared_parameters=True`` so that a set request
            for a misspelt name reaches :meth:`_validate` and is refused with the nearest valid
            name (rclpy's own refusal names no parameter).
        table: the node's :class:`ParamTable` subclass.
        on_change: called with (old, new) after a change was accepted and applied.

    Raises:
        ParamError: the start-up values (defaults, overrides, params file) are invalid.
    """

    def __init__(self, node: Node, table: type[P],
                 on_change: Callable[[P, P], None] | None = None) -> None:
        self._node = node
        self._table = table
        self._specs = {s.name: s for s in table.specs()}
        self._on_change = on_change
        self._pending: P | None = None
        try:
            for spec in self._specs.values():
                node.declare_parameter(spec.name, _default_value(spec), descriptor(spec))
        except (InvalidParameterTypeException, InvalidParameterValueException,
                ParameterException) as exc:
            raise ParamError(str(exc)) from None
        overrides = getattr(node, '_parameter_overrides', {})
        unknown = sorted(n for n in overrides if n not in self._specs and n != 'use_sim_time'
                         and not n.startswith('qos_overrides.'))
        if unknown:
            raise ParamError(unknown_name_error(table.TABLE_NAME, unknown, list(self._specs)))
        self.values: P = table.from_mapping(
            {n: node.get_parameter(n).value for n in self._specs})
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._apply)

    def _validate(self, params: list[Parameter]) -> SetParametersResult:
        unknown = [p.name for p in params
                   if p.name not in self._specs and not self._node.has_parameter(p.name)]
        if unknown:
            return SetParametersResult(successful=False, reason=unknown_name_error(
                self._table.TABLE_NAME, unknown, list(self._specs)))
        changes = {p.name: p.value for p in params if p.name in self._specs}
        if not changes:
            return SetParametersResult(successful=True)
        try:
            self._pending = self._table.from_mapping(changes, base=self.values)
        except ParamError as exc:
            self._pending = None
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply(self, _params: list[Parameter]) -> None:
        new, self._pending = self._pending, None
        if new is None:
            return
        old, self.values = self.values, new
        changed = old.changed(new)
        if changed:
            self._node.get_logger().info(f'parameters updated: {changed}')
        if self._on_change is not None:
            self._on_change(old, new)


class CallbackGuard:
    """Catches what a callback raises, so one bad message never kills or stalls a node.

    Args:
        node: for its logger.
        on_fault: the node's safe output (a zero command); called after every caught exception.
        log_period_s: the same callback's failure is logged at most this often [s].
        cpu_min_window_s: a :meth:`cpu_report` sooner than this after the last one repeats it.
    """

    def __init__(self, node: Node, on_fault: Callable[[], None] | None = None,
                 log_period_s: float = 5.0, cpu_min_window_s: float = 0.25) -> None:
        self._node = node
        self._on_fault = on_fault
        self._log_period_s = log_period_s
        self._last_log: dict[str, float] = {}
        self.counts: dict[str, int] = {}
        self.last_error: str = ''
        # Work accounting (issue 16): calls and thread CPU time per callback name, so a node's
        # CPU splits into its callbacks' work and the rest (executor, DDS threads, wakes).
        self.cpu_ns: dict[str, list[int]] = {}
        self._cpu_mark = (time.monotonic_ns(), time.process_time_ns(), dict[str, int]())
        self._cpu_last: dict[str, str] = {}
        self._cpu_min_window_ns = int(cpu_min_window_s * 1e9)

    def wrap(self, name: str, fn: F) -> F:
        """``fn`` that logs, counts and sends the safe output instead of raising."""
        acc = self.cpu_ns.setdefault(name, [0, 0])   # [calls, thread CPU ns]
        clock = time.thread_time_ns

        @functools.wraps(fn)
        def guarded(*args: Any, **kwargs: Any) -> Any:
            t0 = clock()
            try:
                return fn(*args, **kwargs)
            except (KeyboardInterrupt, ExternalShutdownException, SystemExit):
                raise
            except Exception as exc:
                self.record(name, exc)
                return None
            finally:
                acc[0] += 1
                acc[1] += clock() - t0
        return guarded  # type: ignore[return-value]

    def cpu_report(self) -> dict[str, str]:
        """CPU of one core [%] since the last report: the process, and each callback's work.

        Keys: ``cpu_process_pct`` (all threads of the process: in a container, all its nodes),
        ``cpu_callbacks_pct`` (this node's callbacks), and ``cpu_<name>`` = ``"<pct> % (<calls
        per s>/s, <us per call> us)"`` for each callback. The process minus the callbacks is the
        overhead around the work: the executor, message transport, DDS threads, timer wakes.
        """
        wall, proc, before = self._cpu_mark
        now_wall, now_proc = time.monotonic_ns(), time.process_time_ns()
        if now_wall - wall < self._cpu_min_window_ns and self._cpu_last:
            # A report right after the last one (seen: rclpy's EventsExecutor firing a 1 s
            # timer twice within a millisecond in a container) would be rates over a
            # millisecond, e.g. "76 % (1034/s)": the last window's report stands.
            return dict(self._cpu_last)
        dt = max(1, now_wall - wall)
        out = {'cpu_process_pct': f'{100.0 * (now_proc - proc) / dt:.2f}'}
        total = 0
        rows = {}
        for name, (calls, ns) in self.cpu_ns.items():
            d_calls = calls - before.get(name + '#', 0)
            d_ns = ns - before.get(name, 0)
            total += d_ns
            if d_calls:
                rows[f'cpu_{name}'] = (f'{100.0 * d_ns / dt:.2f} % ({1e9 * d_calls / dt:.1f}/s, '
                                       f'{d_ns / d_calls / 1e3:.0f} us)')
        out['cpu_callbacks_pct'] = f'{100.0 * total / dt:.2f}'
        out.update(rows)
        mark: dict[str, int] = {}
        for name, (calls, ns) in self.cpu_ns.items():
            mark[name], mark[name + '#'] = ns, calls
        self._cpu_mark = (now_wall, now_proc, mark)
        self._cpu_last = out
        return out

    def record(self, name: str, exc: BaseException) -> None:
        """Count, log (rate-limited) and answer with the safe output."""
        self.counts[name] = self.counts.get(name, 0) + 1
        self.last_error = f'{name}: {type(exc).__name__}: {exc}'[:300]
        now = time.monotonic()
        if now - self._last_log.get(name, -1e9) >= self._log_period_s:
            self._last_log[name] = now
            self._node.get_logger().error(
                f'{self.last_error} (input ignored; {self.counts[name]} so far; the node goes on)')
        if self._on_fault is not None:
            try:
                self._on_fault()
            except Exception as fault_exc:
                self._node.get_logger().error(f'safe output failed: {fault_exc}')

    @property
    def total(self) -> int:
        """Exceptions caught so far, all callbacks."""
        return sum(self.counts.values())


def _raise_keyboard_interrupt(_signum: int, _frame: FrameType | None) -> None:
    raise KeyboardInterrupt


def run_nodes(factories: Sequence[Callable[[], Node]], name: str,
              args: list[str] | None = None, *, events_executor: bool = False) -> int:
    """The one ``main()``: create the nodes, spin them on one executor until SIGINT/SIGTERM.

    ``events_executor``: spin on rclpy's EventsExecutor (a C++ event queue) instead of the
    SingleThreadedExecutor, whose Python loop rebuilds the wait set for every message; for nodes
    that wake at a high rate (measured in src/apf_vision/README.md, CPU).

    Own signal handling: rclpy's would shut the context down before ``finally`` could still send
    the safe output. Every node that has ``stop_safely`` gets it called (while the context is
    still up) before it is destroyed. With several factories this is a component container: the
    nodes share one process and one executor, with the same topics and parameters. A node with a
    ``startup()`` method (a lifecycle node configuring and activating itself) has it called once it
    is in the executor; it raises :class:`StartupError` (exit :data:`EXIT_FAILURE`) or
    :class:`~apf_common.params.ParamError` (exit :data:`EXIT_CONFIG`) when the node cannot run.

    Returns:
        The exit code: :data:`EXIT_OK`, :data:`EXIT_CONFIG` for invalid parameters or
        configuration, :data:`EXIT_FAILURE` when a node could not start.
    """
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    signalled: list[int] = []
    if events_executor:
        # A KeyboardInterrupt raised inside a callback that the C++ executor dispatches is
        # reported by it as a FATAL callback error: set a flag instead (spin_once returns within
        # SPIN_WAKE_S and the loop ends).
        def _flag(signum: int, _frame: FrameType | None) -> None:
            signalled.append(signum)
        handler: Callable[[int, FrameType | None], None] = _flag
    else:
        handler = _raise_keyboard_interrupt
    signal.signal(signal.SIGTERM, handler)
    signal.signal(signal.SIGINT, handler)
    nodes: list[Node] = []
    executor: Executor = EventsExecutor() if events_executor else SingleThreadedExecutor()
    code = EXIT_OK
    logger = rclpy.logging.get_logger(name)
    try:
        for factory in factories:
            node = factory()
            nodes.append(node)
            executor.add_node(node)
            startup = getattr(node, 'startup', None)
            if startup is not None:
                startup()
        while rclpy.ok() and not signalled:
            executor.spin_once(timeout_sec=SPIN_WAKE_S)
    except (ParamError, ConfigError, InvalidParameterValueException,
            InvalidParameterTypeException) as exc:
        logger.fatal(f'invalid configuration: {exc}')
        code = EXIT_CONFIG
    except StartupError as exc:
        logger.fatal(str(exc))
        code = EXIT_FAILURE
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)  # a second signal must not cut the stop
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        for node in nodes:
            stop = getattr(node, 'stop_safely', None)
            if stop is not None and rclpy.ok():
                try:
                    stop()
                except Exception as exc:
                    logger.error(f'{node.get_name()}: safe output on shutdown failed: {exc}')
        executor.shutdown(timeout_sec=0.5)
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


class StartupError(RuntimeError):
    """A node could not start for a reason outside its configuration (hardware, a resource)."""


def main_for(factory: Callable[[], Node], name: str, *,
             events_executor: bool = False) -> Callable[[list[str] | None], None]:
    """A console-script ``main(args=None)`` that runs one node and exits with its code."""
    def main(args: list[str] | None = None) -> None:
        code = run_nodes([factory], name, args, events_executor=events_executor)
        if code != EXIT_OK:
            raise SystemExit(code)
    return main
