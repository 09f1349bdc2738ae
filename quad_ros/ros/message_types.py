# Copyright 2026 The quad_ros authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""ROS message types by name, and messages as the YAML ``ros2 topic echo`` prints."""

from __future__ import annotations

import importlib
import math
from typing import Any

import yaml



def import_message_type(name: str) -> type:
    """Import the rclpy message class of a type name.

    Parameters
    ----------
    name : str
        ``pkg/msg/Name`` as the graph reports it, or ``pkg/Name``.

    Returns
    -------
    type
        E.g. ``sensor_msgs.msg.Imu`` for ``"sensor_msgs/msg/Imu"``.

    Raises
    ------
    ImportError
        If the package is not installed or has no such message.
    """
    parts = name.strip("/").split("/")
    if len(parts) == 2:
        parts.insert(1, "msg")
    if len(parts) != 3 or parts[1] != "msg" or not all(parts):
        raise ImportError(f"not a message type name: {name!r}")
    package, _, message = parts
    module = importlib.import_module(f"{package}.msg")
    try:
        return getattr(module, message)
    except AttributeError:
        raise ImportError(f"{package} has no message {message}") from None


def _scalar(value: Any) -> str:
    """Write one field value the way YAML (and ``ros2 topic echo``) does."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return ".nan"
        if math.isinf(value):
            return ".inf" if value > 0 else "-.inf"
        return repr(float(value))
    if isinstance(value, int):
        return str(value)
    text = yaml.safe_dump(value, default_flow_style=True, width=math.inf)
    return text.removesuffix("\n").removesuffix("\n...").strip()


def _is_message(value: Any) -> bool:
    return hasattr(value, "get_fields_and_field_types")


def _message_lines(msg: Any) -> list[str]:
    """Lines of a message at indent 0; nested blocks are indented by two spaces."""
    lines = []
    for field in msg.get_fields_and_field_types():
        value = getattr(msg, field)
        if _is_message(value):
            nested = _message_lines(value)
            if nested:
                lines.append(f"{field}:")
                lines.extend("  " + line for line in nested)
            else:
                lines.append(f"{field}: {{}}")
        elif isinstance(value, str):
            lines.append(f"{field}: {_scalar(value)}")
        elif hasattr(value, "__len__"):
            items = list(value)
            if items and _is_message(items[0]):
                lines.append(f"{field}:")
                for item in items:
                    nested = _message_lines(item) or ["{}"]
                    lines.append("- " + nested[0])
                    lines.extend("  " + line for line in nested[1:])
            else:
                text = ", ".join(_scalar(_plain(item)) for item in items)
                lines.append(f"{field}: [{text}]")
        else:
            lines.append(f"{field}: {_scalar(_plain(value))}")
    return lines


def _plain(value: Any) -> Any:
    """Turn numpy scalars and one-byte ``bytes`` into Python numbers."""
    if isinstance(value, bytes) and len(value) == 1:
        return value[0]
    if hasattr(value, "item") and not isinstance(value, (int, float, str)):
        return value.item()
    return value


def message_to_yaml(msg: Any) -> str:
    """Write a message as YAML text, as ``ros2 topic echo`` prints it.

    Nested messages are blocks, sequences of messages are block lists and
    arrays of numbers are written on one line (``[0.0, 0.0, 1.0]``).

    Parameters
    ----------
    msg : rclpy message
        Any generated message (it has ``get_fields_and_field_types()``).

    Returns
    -------
    str
        The text, ending with a newline.
    """
    lines = _message_lines(msg)
    return "\n".join(lines or ["{}"]) + "\n"
