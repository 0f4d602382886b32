"""Several agents on one machine: their namespaces and serial ports, from launch arguments."""

from __future__ import annotations

INDEX_FIELD = "{index}"


def agent_namespaces(agents: str) -> list[str]:
    """agent_0 .. agent_<N-1> for agents:=N; a mistyped count stops the launch naming it."""
    try:
        count = int(agents)
    except ValueError:
        raise ValueError(f"agents:={agents!r}: expected a number of agents (1 or more)") from None
    if count < 1:
        raise ValueError(f"agents:={count}: expected a number of agents (1 or more)")
    return [f"agent_{index}" for index in range(count)]


def agent_port(port_pattern: str, index: int, count: int) -> str:
    """Agent `index`'s serial device: `port_pattern` with {index} replaced (one of `count`)."""
    if count > 1 and INDEX_FIELD not in port_pattern:
        raise ValueError(f"port_pattern:={port_pattern!r} has no {INDEX_FIELD}: {count} drivers would share one port")
    return port_pattern.replace(INDEX_FIELD, str(index))
