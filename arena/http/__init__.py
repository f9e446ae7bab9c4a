"""HTTP routes: health, REST API, the microcontroller API and static files."""
