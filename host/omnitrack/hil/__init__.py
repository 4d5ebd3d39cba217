"""The HIL bench: runs the plant emulator and the firmware in lock-step over LCM, records the
run, and turns the log into metrics and plots (hil/README.md)."""
