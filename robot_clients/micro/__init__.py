"""Reference client for microcontroller robots (Arduino/ESP8266 style) of the HTTP API."""
