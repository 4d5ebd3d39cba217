"""The HIL bench: runs the plant emulator and a target (the firmware) in lock-step over a
transport, records the run, and scores it from its log (hil/README.md)."""
