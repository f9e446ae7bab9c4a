"""Socket.IO hub: namespaces, the one broadcaster, the video relay."""
