"""Reading LCM logs: streamed events, message types by fingerprint, and the `omnitrack log` tools."""
