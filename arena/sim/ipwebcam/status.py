"""The IP Webcam app's settings and its /status.json, as clients such as pydroid-ipcam read them."""

from __future__ import annotations

ON_OFF = (
    "idle", "audio_only", "overlay", "focus_homing", "night_vision", "motion_detect",
    "motion_display", "gps_active", "ffc", "torch", "manual_sensor",
)  # fmt: skip
CHOICES: dict[str, tuple[str, ...]] = {
    "orientation": ("landscape", "upsidedown", "portrait", "upsidedown_portrait"),
    "mirror_flip": ("none", "mirror", "flip", "mirror,flip"),
    "scenemode": ("auto", "action", "night", "sports", "steadyphoto"),
    "focusmode": ("continuous-video", "continuous-picture", "auto", "infinity", "macro", "off"),
    "whitebalance": ("auto", "daylight", "cloudy-daylight", "fluorescent", "incandescent"),
    "flashmode": ("off", "on", "auto", "torch"),
    "antibanding": ("off", "50hz", "60hz", "auto"),
    "coloreffect": ("none", "mono", "negative", "sepia"),
}
# Integer settings and their ranges.
NUMBERS: dict[str, tuple[int, int]] = {
    "quality": (1, 100),
    "zoom": (100, 400),
    "crop_x": (0, 100),
    "crop_y": (0, 100),
    "motion_limit": (0, 10000),
    "video_chunk_len": (1, 3600),
}
MAX_VALUE_CHARS = 64


class SettingError(ValueError):
    """A settings request the app would not accept (unknown key or bad value)."""


class WebcamSettings:
    """The settings a phone running IP Webcam reports; changed by /settings/<key>?set=<value>."""

    def __init__(self, width: int, height: int, fps: float, quality: int = 80) -> None:
        """Defaults as the app ships them, at this camera's frame size."""
        size = f"{width}x{height}"
        self.values: dict[str, str] = {key: "off" for key in ON_OFF}
        self.values.update({key: options[0] for key, options in CHOICES.items()})
        self.values.update(
            quality=str(quality), zoom="100", crop_x="50", crop_y="50", motion_limit="250",
            video_chunk_len="60", video_size=size, photo_size=size, ip_address="127.0.0.1",
            frame_duration=str(round(1e9 / fps)),
        )  # fmt: skip
        self.values["focusmode"] = "off"  # a calibration holds for one focus only

    def change(self, key: str, value: str) -> None:
        """Apply one setting, or raise SettingError saying why not."""
        if len(value) > MAX_VALUE_CHARS:
            raise SettingError(f"value for {key} is longer than {MAX_VALUE_CHARS} characters")
        if key in ON_OFF:
            if value not in ("on", "off"):
                raise SettingError(f"{key} is on or off, not {value!r}")
        elif key in CHOICES:
            if value not in CHOICES[key]:
                raise SettingError(f"{key} is one of {', '.join(CHOICES[key])}, not {value!r}")
        elif key in NUMBERS:
            low, high = NUMBERS[key]
            if not (value.isdigit() and low <= int(value) <= high):
                raise SettingError(f"{key} is an integer from {low} to {high}, not {value!r}")
            value = str(int(value))
        else:
            raise SettingError(f"unknown setting {key!r}")
        self.values[key] = value

    def status(self, video_connections: int, show_avail: bool = False) -> dict[str, object]:
        """The /status.json body (`?show_avail=1` adds the choices of every setting)."""
        connections = str(video_connections)
        body: dict[str, object] = {
            "video_connections": video_connections,
            "audio_connections": 0,
            "video_status": {"result": "status", "mode": "none"},
            "curvals": {**self.values, "video_connections": connections, "audio_connections": "0"},
        }
        if show_avail:
            avail: dict[str, list[str]] = {key: ["on", "off"] for key in ON_OFF}
            avail.update({key: list(options) for key, options in CHOICES.items()})
            avail["video_size"] = [self.values["video_size"]]
            avail["photo_size"] = [self.values["photo_size"]]
            body["avail"] = avail
        return body
