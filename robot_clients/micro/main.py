"""Example robot loop for MicroPython boards, in the seed firmware's order: localize, report the
own estimate, read every goal segment, get ready, wait for go."""

import time

try:
    from arena_micro import ArenaMicroClient
except ImportError:
    from .arena_micro import ArenaMicroClient

SERVER = "192.168.0.100"
PORT = 8080
AGENT_ID = 1
TOKEN = None  # this robot's agent_token from arena.toml, e.g. "k3y-of-robot-1"


def run(client, polls=100, interval_s=0.5):
    """The seed's sequence; returns the goal path once the mission says go, else None."""
    x, y, theta = client.localize()
    client.put_position(x, y, theta)  # a real robot reports its own odometry estimate here
    path = client.goal_path()  # goal<id>/1 .. goal<id>/<total>
    client.set_ready(1)
    for _ in range(polls):
        if client.get_ready():
            return path
        time.sleep(interval_s)
    return None


if __name__ == "__main__":
    robot = ArenaMicroClient(SERVER, PORT, AGENT_ID, token=TOKEN)
    print("path", run(robot))
