"""Diagnostics as ROS tools read them: one ``DiagnosticStatus`` per task of a node, named
``<node>: <task>`` (``sim: setpoints``, ``ac1/sim: timing``, ``planner: solver``), each with its
current level. A task's status goes out at once when it is set and again every second
(``publish_all``), so a monitor that aggregates by name always shows every task's latest level:
one task's OK never masks another's WARN."""
from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR


class TaskDiagnostics:
    """The tasks of one node on ``/diagnostics`` (``publisher``); ``node`` gives the name and
    the stamp (its clock) and logs every level above OK."""

    def __init__(self, node, publisher, hardware_id: str):
        self.node, self.publisher, self.hardware_id = node, publisher, hardware_id
        self.tasks: dict[str, DiagnosticStatus] = {}

    def status_name(self, task: str) -> str:
        """``<node>: <task>``, the node's name in its namespace (several aircraft share /diagnostics)."""
        return f"{self.node.get_fully_qualified_name().lstrip('/')}: {task}"

    def set(self, task: str, level, message: str, values: dict | None = None, publish: bool = True):
        status = DiagnosticStatus(level=level, name=self.status_name(task), message=message,
                                  hardware_id=self.hardware_id)
        status.values = [KeyValue(key=k, value=str(v)) for k, v in (values or {}).items()]
        previous = self.tasks.get(task)
        self.tasks[task] = status
        if publish:
            self._publish([status])
        if level != OK and (previous is None or previous.message != message):
            self.node.get_logger().warn(f"{task}: {message}")

    def level(self, task: str):
        status = self.tasks.get(task)
        return None if status is None else status.level

    def publish_all(self):
        """Every task's current status in one array (call at 1 Hz)."""
        if self.tasks:
            self._publish(list(self.tasks.values()))

    def _publish(self, statuses):
        array = DiagnosticArray(status=statuses)
        array.header.stamp = self.node.get_clock().now().to_msg()
        self.publisher.publish(array)
