"""Setting a parameter of another node from the entry script (``ros2 param set`` does the same).

The fault injection cuts links this way (``cut_uplinks`` of the stations,
``cut_relays_from`` of an agent; :mod:`.fault_injection`), through the monitor
(:meth:`~.monitor.MissionMonitor.set_parameter`), and so does ``tools/qf_fault.py``.
The call waits for the answer while spinning the executor of the calling node, so
in a run the lockstep clock's acknowledgements are still handled as they arrive
(:mod:`qf_ros.run_executor`).
"""

from __future__ import annotations

import time
from collections.abc import Callable

from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.node import Node

SET_TIMEOUT = 2.0  # [s; wall] for the service to show up, and again for its answer
ANSWER_POLL = 0.05  # [s; wall] longest wait of one spin while the answer is awaited


def set_int_array(node: Node, spin_once: Callable[[float], None], target: str, name: str,
                  values: list[int], timeout: float = SET_TIMEOUT) -> str:
    """Set the integer-array parameter ``name`` of node ``target`` through a client on ``node``.

    :param spin_once: handles at most one ready callback of the executor ``node`` is on,
        waiting up to the given time [s; wall].
    :param timeout: how long to wait for the service, and then for the answer [s; wall].
    :return: '' or the reason it failed.
    """
    client = node.create_client(SetParameters, f"{target}/set_parameters")
    try:
        if not client.wait_for_service(timeout_sec=timeout):
            return f"{target}: parameter service not available"
        request = SetParameters.Request()
        request.parameters = [ParameterMsg(name=name, value=ParameterValue(
            type=ParameterType.PARAMETER_INTEGER_ARRAY, integer_array_value=values))]
        future = client.call_async(request)
        deadline = time.monotonic() + timeout
        while not future.done() and time.monotonic() < deadline:
            spin_once(ANSWER_POLL)
        if not future.done():
            return f"{target}: no answer to set {name}"
        result = future.result().results[0]
        return "" if result.successful else f"{target}: {result.reason}"
    finally:
        node.destroy_client(client)
