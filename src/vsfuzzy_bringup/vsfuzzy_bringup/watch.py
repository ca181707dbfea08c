"""
The experiment runner's view of a running graph: a small rclpy node of its own.

The runner learns where a run is from the graph, never from the text of a node's log: the
planner's ``planner_status`` (state, sample, total), the bridge's ``/diagnostics`` values, and
the graph's endpoint counts for discovery.  It runs in its own context on the experiment's domain,
subscribes with small queues and only spins when the runner asks, so it is never on the
lock-step's critical path (the sim does not wait for it).
"""

from __future__ import annotations

import time
from typing import Callable

__all__ = ['GraphWatch']


class GraphWatch:
    def __init__(
        self, domain_id: int, *, discovery: str | None = None, diagnostics: bool = False
    ) -> None:
        import os

        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from vsfuzzy_msgs.msg import PlannerStatus
        from vsfuzzy_ros import qos
        from vsfuzzy_ros.processes import apply_network_defaults

        # The same discovery settings as the nodes the runner starts (rclpy reads them at init).
        saved = dict(os.environ)
        os.environ.update(apply_network_defaults(dict(os.environ), discovery))
        try:
            self.context = rclpy.Context()
            rclpy.init(context=self.context, domain_id=domain_id)
        finally:
            os.environ.clear()
            os.environ.update(saved)
        self.node = rclpy.create_node('experiment_runner', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.status: PlannerStatus | None = None
        self.node.create_subscription(
            PlannerStatus, 'planner_status', self._on_status, qos.LATCHED
        )
        self.diagnostics: list = []
        self._matched_clients: dict = {}  # node name -> its ~/matched_endpoints client
        if diagnostics:
            from diagnostic_msgs.msg import DiagnosticArray

            self.node.create_subscription(
                DiagnosticArray, '/diagnostics', self.diagnostics.append, 10
            )

    def _on_status(self, msg) -> None:
        self.status = msg

    # ---- what the graph says ------------------------------------------------------------------
    @property
    def planner_state(self) -> int | None:
        return None if self.status is None else self.status.state

    def planner_done(self) -> bool:
        from vsfuzzy_msgs.msg import PlannerStatus

        return self.planner_state == PlannerStatus.STATE_DONE

    def diagnostic_values(self, source: str = 'hardware_bridge') -> dict[str, str]:
        """Return the key/values of the last /diagnostics status of ``source`` ({} before one)."""
        for msg in reversed(self.diagnostics):
            if msg.status and msg.status[0].name.startswith(source):
                return {kv.key: kv.value for kv in msg.status[0].values}
        return {}

    def strangers(self, expected) -> list[str]:
        """
        Return the nodes on this domain beyond ``expected`` (a Counter of '/namespace/name').

        Another run or a user's node on the run's domain would hear, and be heard by, the run's
        nodes: its results could not be trusted.  Names appear once per node (twice for two nodes
        of one name), so a second run's ``/sim`` is seen beside ours.
        """
        from collections import Counter

        seen = Counter(
            f'{ns.rstrip("/")}/{name}' for name, ns in self.node.get_node_names_and_namespaces()
        )
        seen[f'/{self.node.get_name()}'] -= 1  # the runner itself
        return sorted((seen - Counter(expected)).elements())

    def extra_publishers(self, expected: dict[str, int]) -> list[str]:
        """
        Return 'topic: node, ...' for each topic with more publishers than ``expected[topic]``.

        Two nodes of one name may be listed once by the graph; two writers on joint_states are
        two writers.
        """
        out = []
        for topic, count in expected.items():
            infos = self.node.get_publishers_info_by_topic(topic)
            if len(infos) > count:
                who = sorted({f'{i.node_namespace.rstrip("/")}/{i.node_name}' for i in infos})
                out.append(f'{topic}: {len(infos)} publishers ({", ".join(who)})')
        return out

    def endpoints(self, topic: str) -> tuple[int, int]:
        """Return (publishers, subscribers) of ``topic`` that this node has discovered."""
        return self.node.count_publishers(topic), self.node.count_subscribers(topic)

    def set_parameters(self, node: str, values: dict, timeout: float = 10.0) -> list[str]:
        """
        Set parameters of a running node as one set (its ``set_parameters_atomically``).

        Returns [] when they were applied, otherwise the reasons (the node refused, or did not
        answer within ``timeout``).
        """
        from rcl_interfaces.srv import SetParametersAtomically
        from rclpy.parameter import Parameter

        client = self.node.create_client(
            SetParametersAtomically, f'/{node}/set_parameters_atomically'
        )
        try:
            if not client.wait_for_service(timeout_sec=timeout):
                return [f'{node}: no parameter service within {timeout:.0f} s']
            request = SetParametersAtomically.Request(
                parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
            )
            future = client.call_async(request)
            if not self.wait_for(future.done, timeout):
                return [f'{node}: no answer to set_parameters within {timeout:.0f} s']
            result = future.result().result
            return [] if result.successful else [f'{node}: {result.reason}']
        finally:
            self.node.destroy_client(client)

    def matched_endpoints(self, node: str, timeout: float = 5.0) -> dict | None:
        """
        Return a node's matched endpoints (its ``~/matched_endpoints``), None without an answer.

        ``{'publishers': {topic: [n, ...]}, 'subscriptions': {topic: [n, ...]}}``: per endpoint,
        the peers it has matched (vsfuzzy_ros.node.matched_endpoints).
        """
        import json

        from std_srvs.srv import Trigger

        client = self._matched_clients.get(node)
        if client is None:
            client = self._matched_clients[node] = self.node.create_client(
                Trigger, f'/{node}/matched_endpoints'
            )
        if not client.service_is_ready():
            self.spin(0.05)
            return None
        future = client.call_async(Trigger.Request())
        if not self.wait_for(future.done, timeout) or future.result() is None:
            return None
        try:
            return json.loads(future.result().message)
        except ValueError:
            return None

    # ---- waiting ------------------------------------------------------------------------------
    def spin(self, seconds: float) -> None:
        """Handle what arrived, for about ``seconds``."""
        end = time.monotonic() + seconds
        while True:
            self.executor.spin_once(timeout_sec=max(0.0, min(0.05, end - time.monotonic())))
            if time.monotonic() >= end:
                return

    def wait_for(self, condition: Callable[[], bool], timeout: float) -> bool:
        """Spin until ``condition()`` holds (True) or ``timeout`` seconds passed (False)."""
        end = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > end:
                return False
            self.executor.spin_once(timeout_sec=0.05)
        return True

    def close(self) -> None:
        import rclpy

        self.node.destroy_node()
        rclpy.shutdown(context=self.context)

    def __enter__(self) -> 'GraphWatch':
        return self

    def __exit__(self, *exc) -> None:
        self.close()
