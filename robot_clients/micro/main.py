"""Example robot loop for MicroPython boards: localize, report, get ready, wait for go."""

import time

try:
    from arena_micro import ArenaMicroClient
except ImportError:
    from robot_clients.micro.arena_micro import ArenaMicroClient

SERVER = "192.168.0.100"
PORT = 8080
AGENT_ID = 1


def run(client, polls=100, interval_s=0.5):
    """Report ready, then poll until the mission says go; returns the goal path or None."""
    client.set_ready(1)
    for _ in range(polls):
        if client.get_ready():
            return client.goal_path()
        time.sleep(interval_s)
    return None


if __name__ == "__main__":
    robot = ArenaMicroClient(SERVER, PORT, AGENT_ID)
    print("at", robot.localize())
    print("path", run(robot))
