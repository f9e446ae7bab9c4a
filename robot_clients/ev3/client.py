"""The EV3 protocol client: handshake, drive with ttl, odometry, pong, reconnect with backoff."""

from .compat import Jitter, Waiter, json, monotonic, send_all, socket, time, to_text

MAX_LINE = 64 * 1024
CONNECT_TIMEOUT_S = 3.0


class LinkLost(Exception):
    """The connection to the server ended or went silent."""


class Refused(Exception):
    """The server answered the handshake with an error line."""


class Ev3Client(object):
    """Runs the robot: one blocking select loop, no threads, no asyncio (Python 3.5 friendly)."""

    def __init__(self, settings, wheels, clock=monotonic, log=None, pen=None):
        """A client for `settings` driving `wheels` (a motors.Wheels) and `pen` (a motors.Pen,
        or None for a robot without one)."""
        self.settings = settings
        self.wheels = wheels
        self.pen = pen
        self.clock = clock
        self.log = log or (lambda message: None)
        self.connects = 0
        self.last_error = None
        self.pen_down = False
        self._running = True
        self._deadline = None
        self._heartbeat_s = 0.5
        self._buffer = b""
        self._waiter = None
        self._rng = Jitter()

    def shutdown(self):
        """Ask `run` to return (it does within about 0.1 s)."""
        self._running = False

    def run(self):
        """Keep a link to the server until `shutdown`; reconnect with exponential backoff."""
        backoff = 0.2
        while self._running:
            try:
                self.session()
                backoff = 0.2
            except (OSError, ValueError, KeyError, TypeError, LinkLost, Refused) as err:
                self.last_error = str(err)
                self.log("link: %s" % err)
            self._halt()
            if self.pen_down:
                self._set_pen(False)  # no pen on the paper while nobody steers; it is sent again
            delay = backoff * (0.5 + self._rng.random())
            end = self.clock() + delay
            while self._running and self.clock() < end:
                time.sleep(0.05)
            backoff = min(self.settings.backoff_max_s, backoff * 2.0)
        self._halt()

    def session(self):
        """One connection: main-port handshake, pool-port welcome, then serve until lost."""
        port, session = self._ask_port()
        sock = self._connect(port)
        self._waiter = Waiter(sock)
        try:
            self._send(sock, {"type": "hello", "robot": self.settings.robot, "session": session})
            welcome = self._read_one(sock, CONNECT_TIMEOUT_S)
            if welcome.get("type") != "welcome":
                raise Refused("no welcome: %s" % welcome.get("reason", welcome))
            self._heartbeat_s = float(welcome.get("heartbeat_s", 0.5))
            self.connects += 1
            self.log("connected on port %d" % port)
            self._serve(sock)
        finally:
            self._waiter.close()
            sock.close()

    def _ask_port(self):
        """Say hello on the main port and return the assigned (port, session)."""
        sock = self._connect(self.settings.main_port)
        self._waiter = Waiter(sock)
        try:
            hello = {"type": "hello", "robot": self.settings.robot, "protocol": 1}
            if self.settings.token:
                hello["token"] = self.settings.token
            self._send(sock, hello)
            answer = self._read_one(sock, CONNECT_TIMEOUT_S)
        finally:
            self._waiter.close()
            sock.close()
        if answer.get("type") != "assign":
            raise Refused("refused: %s" % answer.get("reason", answer))
        return int(answer["port"]), str(answer["session"])

    def _connect(self, port):
        """Open a TCP connection to the server on a port, with a fresh read buffer."""
        address = socket.getaddrinfo(self.settings.server, port)[0][-1]
        sock = socket.socket()
        sock.settimeout(CONNECT_TIMEOUT_S)
        try:
            sock.connect(address)
        except Exception:
            sock.close()
            raise
        self._buffer = b""
        return sock

    def _serve(self, sock):
        """Exchange messages on the session link, sending odometry, until stopped or lost."""
        period = 1.0 / self.settings.odometry_hz
        silence_s = max(1.0, 3.0 * self._heartbeat_s)
        now = self.clock()
        next_report = now
        last_heard = now
        # Lines that came in the welcome's segment wait in the buffer: act on them now, not when
        # the next bytes arrive (a drive sent right after the welcome, then silence, was ignored).
        for message in self._lines(b""):
            self._obey(sock, message, now)
        while self._running:
            now = self.clock()
            wait = next_report - now
            if self._deadline is not None:
                wait = min(wait, self._deadline - now)
            readable = self._waiter.readable(min(wait, 0.1))
            now = self.clock()
            if readable:
                data = sock.recv(4096)
                if not data:
                    raise LinkLost("server closed the connection")
                last_heard = now
                for message in self._lines(data):
                    self._obey(sock, message, now)
            if self._deadline is not None and now >= self._deadline:
                self._halt()  # the command's ttl ran out: never drive on a stale command
            if now - last_heard > silence_s:
                raise LinkLost("server silent for %.1f s" % (now - last_heard))
            if now >= next_report:
                left, right = self.wheels.speeds()
                self._send(sock, {"type": "odometry", "t": now, "omega_left": left,
                                  "omega_right": right})
                next_report = max(next_report + period, now)

    def _lines(self, data):
        """Add received bytes to the buffer and return the complete JSON objects in it."""
        self._buffer += data
        if len(self._buffer) > MAX_LINE and b"\n" not in self._buffer:
            self._buffer = b""
            return []
        parts = self._buffer.split(b"\n")
        self._buffer = parts.pop()
        messages = []
        for part in parts:
            try:
                message = json.loads(to_text(part))
            except Exception:  # bad UTF-8 or JSON; MicroPython's exceptions vary: skip the line
                continue
            if isinstance(message, dict):
                messages.append(message)
        return messages

    def _obey(self, sock, message, now):
        """Act on one server message: drive, stop, ping, pen or error."""
        kind = message.get("type")
        if kind == "drive":
            try:
                left = float(message["left"])
                right = float(message["right"])
                ttl = float(message.get("ttl_s", 0.3))
            except (KeyError, TypeError, ValueError):
                return
            top = self.settings.max_speed_rad_s
            left = max(-top, min(top, left))
            right = max(-top, min(top, right))
            self.wheels.set_speeds(left, right)
            self._deadline = now + max(0.0, min(ttl, 2.0))
        elif kind == "stop":
            self._halt()
            # Said on the console, unlike a ttl running out (every released key ends that way):
            # who stopped the robot is the first thing asked when it stops mid-drive.
            self.log("stopped by the server")
        elif kind == "ping":
            pong = {"type": "pong"}
            if "id" in message:
                pong["id"] = message["id"]
            self._send(sock, pong)
        elif kind == "pen":
            self._set_pen(bool(message.get("down")))
        elif kind == "error":
            self.last_error = str(message.get("reason"))
            self.log("server: %s" % self.last_error)

    def _set_pen(self, down):
        """Lower or lift the pen (the motor turns on its own; the loop goes on)."""
        self.pen_down = down
        if self.pen is not None:
            self.pen.set(down)

    def _halt(self):
        """Stop the wheels and forget the current command's deadline."""
        self._deadline = None
        self.wheels.stop()

    def _read_one(self, sock, timeout_s):
        """Wait up to timeout_s for one line and return it as a JSON object."""
        end = self.clock() + timeout_s
        while True:
            if b"\n" in self._buffer:
                line, self._buffer = self._buffer.split(b"\n", 1)
                message = json.loads(to_text(line))
                if not isinstance(message, dict):
                    raise ValueError("server sent a non-object")
                return message
            left = end - self.clock()
            if left <= 0:
                raise LinkLost("no answer within %.1f s" % timeout_s)
            if self._waiter.readable(min(left, 0.5)):
                data = sock.recv(4096)
                if not data:
                    raise LinkLost("server closed the connection")
                self._buffer += data
                if len(self._buffer) > MAX_LINE:
                    raise ValueError("answer line too long")

    def _send(self, sock, message):
        """Write one message as a JSON line."""
        send_all(sock, json.dumps(message).encode("utf-8") + b"\n")
