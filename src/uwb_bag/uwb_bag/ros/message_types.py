"""The installed rclpy message classes that play publishes and record subscribes with."""

import importlib


def message_class(msgtype: str):
    """The rclpy class of 'pkg/msg/Name', or None when that package is not installed."""
    package, _, name = msgtype.partition("/msg/")
    try:
        return getattr(importlib.import_module(f"{package}.msg"), name)
    except (ImportError, AttributeError):
        return None
