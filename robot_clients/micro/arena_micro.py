"""Reference client of the microcontroller HTTP API; runs on CPython and MicroPython (raw sockets)."""

# ruff: noqa: UP031 - %-formatting on purpose: this file must parse as Python 3.5 and MicroPython

try:
    import usocket as socket
except ImportError:
    import socket

try:
    import ujson as json
except ImportError:
    import json


class ApiError(Exception):
    """The server answered with an error status; `status` and `reason` say which and why."""

    def __init__(self, status, reason):
        """Keep the HTTP status and the server's reason."""
        Exception.__init__(self, "HTTP %d: %s" % (status, reason))
        self.status = status
        self.reason = reason


class ArenaMicroClient:
    """The seed's four calls (localize, put position, set ready, get ready) plus goal segments."""

    def __init__(self, host, port=8080, agent_id=1, timeout=3.0, token=None):
        """A client for agent `agent_id` of the arena server at `host:port`; `token` is the
        robot's `agent_token` from arena.toml, if it has one."""
        self.host = host
        self.port = port
        self.agent_id = agent_id
        self.timeout = timeout
        self.token = token

    def request(self, method, path, body=None):
        """One HTTP/1.0 request; returns the decoded JSON body or raises ApiError/OSError."""
        payload = b""
        if body is not None:
            payload = json.dumps(body).encode()
        head = "%s %s HTTP/1.0\r\nHost: %s\r\nContent-Type: application/json\r\n" % (
            method,
            path,
            self.host,
        )
        if self.token:
            head += "X-Agent-Token: %s\r\n" % self.token
        head += "Content-Length: %d\r\nConnection: close\r\n\r\n" % len(payload)
        address = socket.getaddrinfo(self.host, self.port)[0][-1]
        sock = socket.socket()
        try:
            sock.settimeout(self.timeout)
            sock.connect(address)
            _send_all(sock, head.encode() + payload)
            raw = _read_all(sock)
        finally:
            sock.close()
        return _parse_response(raw)

    def localize(self):
        """`GET /agents/<id>`: the tracked position as (x, y, theta)."""
        data = self.request("GET", "/agents/%d" % self.agent_id)
        x, y, theta = data["position"]
        return x, y, theta

    def put_position(self, x, y, theta):
        """`PUT /agentsLocal/<id>`: report the robot's own odometry estimate."""
        return self.request("PUT", "/agentsLocal/%d" % self.agent_id, {"position": [x, y, theta]})

    def set_ready(self, ready=1):
        """`PUT /agentReady/<id>`: tell the server this robot is ready (1) or not (0)."""
        return self.request("PUT", "/agentReady/%d" % self.agent_id, {"ready": ready})

    def get_ready(self, mission=1):
        """`GET /agentGo/<mission>`: True once every agent of the mission is ready."""
        return self.request("GET", "/agentGo/%d" % mission)["ready"] == 1

    def goal(self, segment):
        """`GET /goal<id>/<segment>`: one segment of this robot's goal path, numbered from 1."""
        return self.request("GET", "/goal%d/%d" % (self.agent_id, segment))

    def segments(self):
        """Yield every segment in order, 1 to `total`, as the seed's firmware reads them."""
        first = self.goal(1)
        yield first
        for number in range(2, first["total"] + 1):
            yield self.goal(number)

    def goal_path(self):
        """All segments of the goal path joined (for robots with the memory to hold it)."""
        path = []
        for segment in self.segments():
            path.extend(segment["path"])
        return path


def _send_all(sock, data):
    """Send every byte of data, looping over partial sends."""
    sent = 0
    while sent < len(data):
        count = sock.send(data[sent:])
        if not count:
            raise OSError("connection closed while sending")
        sent += count


def _read_all(sock):
    """Read until the server closes the connection, refusing more than 16 KiB."""
    chunks = []
    size = 0
    while True:
        chunk = sock.recv(512)
        if not chunk:
            break
        chunks.append(chunk)
        size += len(chunk)
        if size > 16384:
            raise OSError("response too large")
    return b"".join(chunks)


def _parse_response(raw):
    """Split a raw HTTP response and return its JSON body; ApiError on 4xx/5xx."""
    split = raw.find(b"\r\n\r\n")
    if split < 0:
        raise OSError("malformed HTTP response")
    status_line = raw[: raw.find(b"\r\n")].decode()
    parts = status_line.split(" ")
    if len(parts) < 2 or not parts[1].isdigit():
        raise OSError("malformed status line")
    status = int(parts[1])
    body = raw[split + 4 :]
    try:
        data = json.loads(body.decode()) if body else {}
    except ValueError:
        data = {"error": body.decode()[:100]}
    if status >= 400:
        raise ApiError(status, data.get("error", "") if isinstance(data, dict) else "")
    return data
